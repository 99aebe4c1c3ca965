#include <gtest/gtest.h>

#include <complex>

#include "common/linear.hpp"
#include "plant/plant.hpp"
#include "test_support.hpp"

namespace qcar {
namespace {

using testing::scenario_with;

// Open-loop CVODE at default tolerances must match the exact solution to this.
constexpr double kOpenLoopTolerance_m = 1e-8;
constexpr double kOpenLoopTolerance_m_per_s = 1e-7;
constexpr double kStaticTolerance_m = 1e-9;

TEST(QuarterCarPlant, OpenLoopStepResponseMatchesMatrixExponential) {
  const Scenario s = scenario_with({"road.type=none", "plant.initial_state=[0.01, -0.02, 0.3, 0.1]"});
  QuarterCarPlant plant(s);
  const Vector4 x0(0.01, -0.02, 0.3, 0.1);
  constexpr double kForce_N = 1000.0;
  double worst_position = 0, worst_velocity = 0;
  for (std::int64_t k = 0; k < s.run.steps(); ++k) {
    plant.advance({k, k * s.run.step_ns, kForce_N});
    // Reference straight from t = 0, not step by step: e^{At} x0 + Gamma(t) u.
    const double t = to_seconds((k + 1) * s.run.step_ns);
    const ZeroOrderHold exact = zero_order_hold(plant.model().a(), plant.model().b(), t);
    const Vector4 expected = exact.phi * x0 + exact.gamma * kForce_N;
    const Vector4 error = (plant.state() - expected).cwiseAbs();
    worst_position = std::max({worst_position, error(0), error(1)});
    worst_velocity = std::max({worst_velocity, error(2), error(3)});
  }
  EXPECT_LT(worst_position, kOpenLoopTolerance_m);
  EXPECT_LT(worst_velocity, kOpenLoopTolerance_m_per_s);
}

TEST(QuarterCarPlant, StaticDeflectionUnderConstantRoadHeightIsEquilibrium) {
  // Road steps up by H; a constant force F compresses nothing at the tire
  // and stretches the suspension by F/k2: x1 = H, x2 = H + F/k2.
  const Scenario s = scenario_with(
      {"road.type=step", "road.height=0.05", "road.start=1", "run.duration=40", "run.step=0.005"});
  QuarterCarPlant plant(s);
  constexpr double kForce_N = 500.0;
  for (std::int64_t k = 0; k < s.run.steps(); ++k) plant.advance({k, k * s.run.step_ns, kForce_N});
  EXPECT_NEAR(plant.state()(0), 0.05, kStaticTolerance_m);
  EXPECT_NEAR(plant.state()(1), 0.05 + kForce_N / s.vehicle.k2_N_per_m, kStaticTolerance_m);
  EXPECT_NEAR(plant.state()(2), 0.0, kStaticTolerance_m);
  EXPECT_NEAR(plant.state()(3), 0.0, kStaticTolerance_m);
}

TEST(QuarterCarPlant, RoadIsContinuousInsideTheStepNotSampled) {
  // Steady state under a sine road equals the frequency response
  // Im[(jw I - A)^{-1} W (a, j w a)^T e^{jwt}]. A road sampled once per
  // step would be off by ~w h / 2 in phase, far above the tolerance.
  const Scenario s = scenario_with({"road.type=sine", "road.amplitude=0.01", "road.wavelength=4", "road.start=0",
                                    "run.duration=25", "run.step=0.01", "actuator.delay=0", "controller.model_delay=0"});
  QuarterCarPlant plant(s);
  const double w = 2 * 3.14159265358979323846 * s.vehicle.speed_m_per_s / 4.0;
  using C = std::complex<double>;
  const Eigen::Vector4cd response =
      (C(0, w) * Eigen::Matrix4cd::Identity() - plant.model().a().cast<C>())
          .partialPivLu()
          .solve(plant.model().w().cast<C>() * Eigen::Vector2cd(C(0.01, 0), C(0, 0.01 * w)));
  double worst = 0;
  for (std::int64_t k = 0; k < s.run.steps(); ++k) {
    plant.advance({k, k * s.run.step_ns, 0.0});
    const double t = to_seconds((k + 1) * s.run.step_ns);
    if (t < 20) continue;  // transients have decayed below 1e-12 by then
    const Eigen::Vector4cd phasor = response * std::exp(C(0, w * t));
    worst = std::max(worst, (plant.state() - phasor.imag()).head<2>().cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, kOpenLoopTolerance_m);
}

// plant.integrator = "exact" against CVODE on the paper's bump, with forces
// of the paper run's size: the road is the only approximation (cubic
// between steps, O(h^4)), so what is left is mostly CVODE's tolerance.
constexpr double kExactVsCvode_m = 1e-8;
constexpr double kExactVsCvode_m_per_s = 1e-7;

TEST(QuarterCarPlant, ExactIntegratorMatchesCvodeOnTheBumpRoad) {
  const Scenario cvode = scenario_with({"road.type=bump", "run.duration=3"});
  const Scenario exact = scenario_with({"road.type=bump", "run.duration=3", "plant.integrator=exact"});
  QuarterCarPlant a(cvode), b(exact);
  double worst_position = 0, worst_velocity = 0;
  for (std::int64_t k = 0; k < cvode.run.steps(); ++k) {
    const double force_N = 800.0 * std::sin(0.01 * static_cast<double>(k));
    a.advance({k, k * cvode.run.step_ns, force_N});
    b.advance({k, k * exact.run.step_ns, force_N});
    const Vector4 error = (a.state() - b.state()).cwiseAbs();
    worst_position = std::max({worst_position, error(0), error(1)});
    worst_velocity = std::max({worst_velocity, error(2), error(3)});
  }
  EXPECT_LT(worst_position, kExactVsCvode_m);
  EXPECT_LT(worst_velocity, kExactVsCvode_m_per_s);
  EXPECT_GT(a.state().cwiseAbs().maxCoeff(), 1e-4);  // the bump did move it
  std::printf("exact vs cvode: %.3g m, %.3g m/s\n", worst_position, worst_velocity);
}

TEST(QuarterCarPlant, ExactIntegratorIsExactWithoutRoad) {
  const Scenario s =
      scenario_with({"road.type=none", "plant.integrator=exact", "plant.initial_state=[0.01, -0.02, 0.3, 0.1]"});
  QuarterCarPlant plant(s);
  const Vector4 x0(0.01, -0.02, 0.3, 0.1);
  constexpr double kForce_N = 1000.0;
  for (std::int64_t k = 0; k < s.run.steps(); ++k) plant.advance({k, k * s.run.step_ns, kForce_N});
  const ZeroOrderHold reference =
      zero_order_hold(plant.model().a(), plant.model().b(), to_seconds(s.run.steps() * s.run.step_ns));
  EXPECT_LT((plant.state() - (reference.phi * x0 + reference.gamma * kForce_N)).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_EQ(plant.solver_statistics().intervals, 0);
}

// The road's response is one CVODE trajectory, never restarted: about one
// internal step per lockstep step (its bound), where a CVODE restarted at
// every step for the force's jump took 9 to 10, from order 1 each time.
TEST(QuarterCarPlant, CvodeIsNotRestartedAtEveryStep) {
  const Scenario s = scenario_with({"road.type=bump", "run.duration=1"});
  QuarterCarPlant plant(s);
  for (std::int64_t k = 0; k < s.run.steps(); ++k)
    plant.advance({k, k * s.run.step_ns, 800.0 * std::sin(0.01 * static_cast<double>(k))});
  const CvodeStatistics stats = plant.solver_statistics();
  EXPECT_EQ(stats.intervals, s.run.steps());
  EXPECT_GE(stats.steps, stats.intervals);        // at most run.step per internal step
  EXPECT_LT(stats.steps, 2 * stats.intervals);
  EXPECT_GE(stats.rhs_evals, stats.steps);        // at least one evaluation per internal step
  EXPECT_LT(stats.rhs_evals, 2 * stats.intervals);
  std::printf("cvode: %.2f internal steps, %.2f rhs evaluations per interval\n",
              static_cast<double>(stats.steps) / static_cast<double>(stats.intervals),
              static_cast<double>(stats.rhs_evals) / static_cast<double>(stats.intervals));
}

TEST(QuarterCarModel, DerivedOutputsFollowTheirDefinitions) {
  const Scenario s = scenario_with({});
  const QuarterCarModel model(s.vehicle);
  const Vector4 x(0.01, 0.03, -0.2, 0.5);
  const RoadSample road{0.02, 0.4};
  EXPECT_DOUBLE_EQ(model.body_acceleration(x, 100.0), (27000.0 * (0.01 - 0.03) + 935.0 * (-0.2 - 0.5) + 100.0) / 320.0);
  EXPECT_DOUBLE_EQ(model.tire_load(x, road), 211180.0 * (0.02 - 0.01) + 20.0 * (0.4 + 0.2));
  EXPECT_DOUBLE_EQ(QuarterCarModel::suspension_travel(x), 0.02);
  // Body acceleration is the fourth row of the dynamics.
  EXPECT_NEAR(model.body_acceleration(x, 100.0), model.derivatives(x, 100.0, road)(3), 1e-12);
}

}  // namespace
}  // namespace qcar

namespace qcar {
namespace {

// The exact step splits into the free response, the force's and the road's
// w_k: road_effect() is what the step adds for the road, and nothing on a
// flat road.
TEST(ExactStep, TheRoadsEffectIsWhatTheStepAddsForTheRoad) {
  const QuarterCarModel model(testing::scenario_with({}).vehicle);
  const ExactStep step(model, 0.001);
  const Vector4 x(0.01, 0.03, -0.2, 0.1);
  const RoadSample flat{0, 0}, r0{0.012, 0.4}, r1{0.0125, 0.35};
  EXPECT_EQ(step.road_effect(flat, flat), Vector4::Zero());
  const Vector4 with_road = step.next(x, 800, r0, r1);
  const Vector4 without = step.next(x, 800, flat, flat);
  const Vector4 w = step.road_effect(r0, r1);
  EXPECT_GT(w.norm(), 0);
  EXPECT_LT((with_road - without - w).norm(), 1e-15);
}

}  // namespace
}  // namespace qcar
