#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "actuator/transport_delay.hpp"
#include "test_support.hpp"

namespace qcar {
namespace {

constexpr TimeNs kStep_ns = 1'000'000;
constexpr double kLinearModelTolerance_N = 1e-9;

ActuatorConfig config(double delay_s, std::int64_t cells = 0, double courant = 1.0, double lag_s = 0,
                      double limit_N = 0) {
  return {seconds_to_ns(delay_s), cells, courant, lag_s, limit_N};
}

std::vector<double> random_commands(std::size_t n) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> dist(-3000, 3000);
  std::vector<double> u(n);
  for (auto& v : u) v = dist(rng);
  return u;
}

std::vector<double> run(TransportDelayActuator& act, const std::vector<double>& commands) {
  std::vector<double> out;
  for (std::size_t k = 0; k < commands.size(); ++k)
    out.push_back(act.apply({static_cast<std::int64_t>(k), 0, commands[k]}).force_N);
  return out;
}

TEST(TransportDelayActuator, CourantOneIsAnExactShift) {
  TransportDelayActuator act(config(0.035), kStep_ns);
  ASSERT_EQ(act.delay_steps(), 35);
  ASSERT_EQ(act.courant(), 1.0);
  const auto u = random_commands(500);
  const auto out = run(act, u);
  for (std::size_t k = 0; k < u.size(); ++k) EXPECT_EQ(out[k], k < 35 ? 0.0 : u[k - 35]) << "k = " << k;
}

TEST(TransportDelayActuator, FinerGridAtCourantOneIsStillExact) {
  TransportDelayActuator act(config(0.035, 140), kStep_ns);
  EXPECT_EQ(act.substeps(), 4);
  EXPECT_EQ(act.courant(), 1.0);
  const auto u = random_commands(200);
  const auto out = run(act, u);
  for (std::size_t k = 35; k < u.size(); ++k) EXPECT_EQ(out[k], u[k - 35]);
}

TEST(TransportDelayActuator, ZeroDelayPassesTheCommandThrough) {
  TransportDelayActuator act(config(0.0), kStep_ns);
  const auto u = random_commands(50);
  EXPECT_EQ(run(act, u), u);
}

TEST(TransportDelayActuator, UpwindGridsConvergeToTheShiftAndConserveImpulse) {
  // A smooth pulse; at Courant 0.5 upwind diffuses by (dx/2)(1 - c), which
  // halves with each halving of dx: first-order convergence.
  std::vector<double> u(400, 0.0);
  for (std::size_t k = 0; k < 100; ++k) u[k] = 1000 * std::pow(std::sin(3.14159265358979 * static_cast<double>(k) / 100.0), 2);
  double previous_error = INFINITY;
  for (std::int64_t refine : {1, 2, 4, 8, 16}) {
    TransportDelayActuator act(config(0.035, 35 * refine, 0.5), kStep_ns);
    EXPECT_DOUBLE_EQ(act.courant(), 0.5);
    const auto out = run(act, u);
    double error = 0, impulse_in = 0, impulse_out = 0;
    for (std::size_t k = 0; k < u.size(); ++k) {
      error = std::max(error, std::abs(out[k] - (k < 35 ? 0.0 : u[k - 35])));
      impulse_in += u[k];
      impulse_out += out[k];
    }
    EXPECT_GT(error, 0.0) << "upwind at c < 1 is not exact";
    EXPECT_LT(error, 0.6 * previous_error) << "cells = " << 35 * refine;
    EXPECT_NEAR(impulse_out, impulse_in, 1e-9 * impulse_in);
    previous_error = error;
  }
}

TEST(TransportDelayActuator, LagAppliesTheExactMeanOfTheFirstOrderResponse) {
  // Constant command v from t = 0: y(t) = v (1 - e^{-t/tau}); the impulse
  // of the applied force over k steps must equal the integral of y.
  constexpr double tau = 0.02, v = 800, h = 0.001;
  TransportDelayActuator act(config(0.0, 0, 1.0, tau), kStep_ns);
  double impulse = 0;
  for (int k = 0; k < 100; ++k) {
    impulse += act.apply({k, 0, v}).force_N * h;
    const double t = (k + 1) * h;
    EXPECT_NEAR(impulse, v * (t - tau * (1 - std::exp(-t / tau))), 1e-12 * v);
  }
}

TEST(TransportDelayActuator, SaturationClampsTheAppliedForce) {
  TransportDelayActuator act(config(0.002, 0, 1.0, 0, 1500), kStep_ns);
  const auto out = run(act, {4000, -4000, 100, 0, 0});
  EXPECT_EQ(out, (std::vector<double>{0, 0, 1500, -1500, 100}));
}

// What a pipelined actuator publishes ahead of its input (force_ahead) is,
// bit for bit, what the actuator gives there once the commands up to the
// lead before it are in, on every grid, with the lag and the limit.
TEST(TransportDelayActuator, TheForceAheadIsTheForceToComeWithinTheLead) {
  for (const ActuatorConfig& c : {config(0.035), config(0.035, 0, 1.0, 0.004), config(0.035, 0, 1.0, 0.004, 900),
                                  config(0.035, 70, 0.9), config(0.035, 70, 0.9, 0.004, 900), config(0.002)}) {
    const std::vector<double> commands = random_commands(200);
    TransportDelayActuator reference(c, kStep_ns), consumed(c, kStep_ns);
    const std::vector<double> out = run(reference, commands);
    const std::int64_t lead = consumed.lead_steps();
    ASSERT_GT(lead, 0);
    for (std::int64_t k = 0; k + lead < 200; ++k) {
      // Consumed through k: the forces through k + lead are determined.
      consumed.apply({k, 0, commands[static_cast<std::size_t>(k)]});
      for (std::int64_t ahead = k + 1; ahead <= k + lead; ++ahead)
        ASSERT_EQ(consumed.force_ahead(ahead), out[static_cast<std::size_t>(ahead)])
            << "step " << ahead << " with commands through " << k << ", lead " << lead << ", cells " << c.cells
            << ", lag " << c.lag_s << ", limit " << c.limit_N;
    }
  }
}

TEST(TransportDelayActuator, LinearModelReproducesTheStepMap) {
  for (const auto& c : {config(0.035), config(0.01, 23, 0.7, 0.005), config(0, 0, 1, 0.01)}) {
    TransportDelayActuator act(c, kStep_ns);
    const DiscreteLinearSystem sys = act.linear_model();
    Eigen::VectorXd s = Eigen::VectorXd::Zero(sys.states());
    const auto u = random_commands(120);
    for (std::size_t k = 0; k < u.size(); ++k) {
      const double expected = (sys.h * s)(0) + sys.j.coeff(0, 0) * u[k];
      s = sys.f * s + Eigen::VectorXd(sys.g * Eigen::VectorXd::Constant(1, u[k]));
      EXPECT_NEAR(act.apply({static_cast<std::int64_t>(k), 0, u[k]}).force_N, expected, kLinearModelTolerance_N);
    }
  }
}

}  // namespace
}  // namespace qcar
