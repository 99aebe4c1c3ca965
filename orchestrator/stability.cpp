#include "orchestrator/stability.hpp"

#include <cmath>
#include <complex>

#include "actuator/transport_delay.hpp"
#include "common/linear.hpp"
#include "controller/controller.hpp"
#include "plant/quarter_car.hpp"

namespace qcar {

Eigen::MatrixXd lifted_closed_loop(const Scenario& s) {
  const QuarterCarModel model(s.vehicle);
  const ZeroOrderHold zoh = zero_order_hold(model.a(), model.b(), to_seconds(s.run.step_ns));
  // X_k -> sensor link -> controller -> command link -> actuator -> u_k; the
  // links at their constant delays (jitter and loss are not linear).
  const DiscreteLinearSystem sensor_link = delay_line(4, s.network.sensor.delay_ns / s.run.step_ns);
  const DiscreteLinearSystem command_link = delay_line(1, s.network.command.delay_ns / s.run.step_ns);
  const DiscreteLinearSystem chain =
      series(series(series(sensor_link, make_controller(s)->linear_model()), command_link),
             TransportDelayActuator(s.actuator, s.run.step_ns).linear_model());
  // With u_k = H c_k + J X_k:  X' = (Phi + Gamma J) X + Gamma H c,  c' = F c + G X.
  const Eigen::Index nc = chain.states();
  Eigen::MatrixXd m(4 + nc, 4 + nc);
  m << zoh.phi + zoh.gamma * chain.j, zoh.gamma * chain.h, chain.g, chain.f;
  return m;
}

StabilityReport analyse_stability(const Scenario& s) {
  const Eigen::MatrixXd m = lifted_closed_loop(s);
  StabilityReport r;
  r.lifted_states = m.rows();
  r.spectral_radius = Eigen::EigenSolver<Eigen::MatrixXd>(m, false).eigenvalues().cwiseAbs().maxCoeff();
  r.stable = r.spectral_radius < 1.0;
  return r;
}

DelayMarginReport discrete_delay_margin(const Scenario& s, std::int64_t max_steps) {
  DelayMarginReport r;
  r.scenario_delay_steps = s.actuator.delay_ns / s.run.step_ns;
  r.scanned_up_to_steps = max_steps;
  Scenario varied = s;
  varied.actuator.cells = 0;
  for (std::int64_t d = 0; d <= max_steps; ++d) {
    varied.actuator.delay_ns = d * s.run.step_ns;
    if (!analyse_stability(varied).stable) continue;
    if (!r.stable_intervals.empty() && r.stable_intervals.back().last_steps == d - 1)
      r.stable_intervals.back().last_steps = d;
    else
      r.stable_intervals.push_back({d, d});
  }
  for (const auto& interval : r.stable_intervals)
    if (interval.first_steps <= r.scenario_delay_steps && r.scenario_delay_steps <= interval.last_steps)
      r.around_scenario = interval;
  return r;
}

std::int64_t extra_link_delay_tolerated(const Scenario& s, const std::string& link, std::int64_t max_steps) {
  Scenario varied = s;
  NetworkLinkConfig& config = link == "sensor" ? varied.network.sensor : varied.network.command;
  const TimeNs base = config.delay_ns;
  for (std::int64_t n = 0; n <= max_steps; ++n) {
    config.delay_ns = base + n * s.run.step_ns;
    if (!analyse_stability(varied).stable) return n - 1;
  }
  return max_steps;
}

ContinuousMarginReport continuous_sfc_delay_margin(const Scenario& s) {
  constexpr double kPi = 3.14159265358979323846;
  const QuarterCarModel model(s.vehicle);
  const Eigen::Matrix<double, 1, 4> gain = Eigen::Map<const Eigen::Matrix<double, 1, 4>>(s.controller.gain.data());
  ContinuousMarginReport r;
  const Eigen::Matrix4d closed = model.a() + model.b() * gain;
  r.stable_without_delay = Eigen::EigenSolver<Eigen::Matrix4d>(closed, false).eigenvalues().real().maxCoeff() < 0;

  using Complex = std::complex<double>;
  const Eigen::Matrix4cd a = model.a().cast<Complex>();
  const Eigen::Vector4cd b = model.b().cast<Complex>();
  const Eigen::RowVector4cd k = gain.cast<Complex>();
  auto loop = [&](double w) -> Complex {
    const Eigen::Matrix4cd resolvent = Complex(0, w) * Eigen::Matrix4cd::Identity() - a;
    return -(k * resolvent.partialPivLu().solve(b))(0);
  };
  auto excess = [&](double w) { return std::abs(loop(w)) - 1.0; };

  // Log-spaced scan for |L(jw)| = 1, each crossing refined by bisection.
  constexpr int kPoints = 20000;
  const double w_lo = 1e-3, w_hi = 1e6;
  double prev_w = w_lo, prev_e = excess(w_lo);
  r.delay_margin_s = INFINITY;
  for (int i = 1; i <= kPoints; ++i) {
    const double w = w_lo * std::pow(w_hi / w_lo, static_cast<double>(i) / kPoints);
    const double e = excess(w);
    if ((prev_e > 0) != (e > 0)) {
      double lo = prev_w, hi = w;
      for (int it = 0; it < 200 && hi - lo > 1e-14 * hi; ++it) {
        const double mid = 0.5 * (lo + hi);
        ((excess(mid) > 0) == (prev_e > 0) ? lo : hi) = mid;
      }
      const double wc = 0.5 * (lo + hi);
      const double phase_margin = std::fmod(std::arg(loop(wc)) + 3 * kPi, 2 * kPi);  // arg L + pi in [0, 2pi)
      const double delay = phase_margin / wc;
      if (delay < r.delay_margin_s) {
        r.has_crossover = true;
        r.delay_margin_s = delay;
        r.crossover_rad_per_s = wc;
        r.phase_margin_deg = phase_margin * 180 / kPi;
      }
    }
    prev_w = w;
    prev_e = e;
  }
  return r;
}

}  // namespace qcar
