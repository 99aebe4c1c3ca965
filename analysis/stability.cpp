#include "analysis/stability.hpp"

#include <cmath>
#include <complex>
#include <cstdio>

#include <Spectra/GenEigsSolver.h>
#include <Spectra/MatOp/SparseGenMatProd.h>

#include "actuator/transport_delay.hpp"
#include "common/linear.hpp"
#include "common/termination.hpp"
#include "controller/controller.hpp"
#include "plant/quarter_car.hpp"

namespace qcar {

namespace {
// A long analysis answers SIGINT and SIGTERM at once (Interrupted).
void throw_if_signalled() {
  if (const int sig = terminating_signal(); sig != 0) throw Interrupted(sig);
}
}  // namespace

SparseMatrix lifted_closed_loop(const Scenario& s) {
  const QuarterCarModel model(s.vehicle);
  const ZeroOrderHold zoh = zero_order_hold(model.a(), model.b(), to_seconds(s.run.step_ns));
  // X_k -> sensor link -> controller -> command link -> actuator -> u_k; the
  // links at their constant delays (jitter and loss are not linear). The
  // controller is linear and time-invariant, so delaying its input X by n
  // steps equals delaying its output U by n: both links are one delay line
  // after it, with n instead of 4n states and the same trajectory of X from
  // zero registers (a four-channel line also crowds the spectrum, which
  // stalled the sparse eigenvalue iteration).
  const DiscreteLinearSystem links =
      delay_line(1, (s.network.sensor.delay_ns + s.network.command.delay_ns) / s.run.step_ns);
  const DiscreteLinearSystem chain = series(series(make_controller(s)->linear_model(), links),
                                            TransportDelayActuator(s.actuator, s.run.step_ns).linear_model(throw_if_signalled));
  // With u_k = H c_k + J X_k:  X' = (Phi + Gamma J) X + Gamma H c,  c' = F c + G X.
  const SparseMatrix gamma = zoh.gamma.sparseView(0.0, 0.0);
  const Eigen::MatrixXd plant = zoh.phi + zoh.gamma * Eigen::MatrixXd(chain.j);
  return block_matrix(plant.sparseView(0.0, 0.0), gamma * chain.h, chain.g, chain.f);
}

namespace {

// Up to kDenseUpTo states the dense QR algorithm (all eigenvalues); above
// it implicitly restarted Arnoldi (Spectra) for the one of largest
// magnitude, which on these shift-register systems agrees with the dense
// answer to about 1e-11 and is more accurate for long delays (the dense
// eigenvalues of a long nilpotent shift are ill-conditioned). Arnoldi may
// not converge when the largest eigenvalues crowd a circle (SFC with a
// long delay): then dense if still affordable, else a note.
constexpr Eigen::Index kDenseUpTo = 150;
constexpr Eigen::Index kDenseFallbackUpTo = 800;
constexpr double kSparseSecondsAt10kStates = 6.2;
constexpr double kMaxAnalysisSeconds = 60;

double dense_spectral_radius(const SparseMatrix& m) {
  return Eigen::EigenSolver<Eigen::MatrixXd>(Eigen::MatrixXd(m), false).eigenvalues().cwiseAbs().maxCoeff();
}

// The sparse product, which answers a terminating signal between two
// products (Interrupted): a long iteration must not outlast SIGINT.
class InterruptibleProduct {
 public:
  using Scalar = double;
  explicit InterruptibleProduct(const SparseMatrix& m) : product_(m) {}
  Eigen::Index rows() const { return product_.rows(); }
  Eigen::Index cols() const { return product_.cols(); }
  void perform_op(const Scalar* x_in, Scalar* y_out) const {
    throw_if_signalled();
    product_.perform_op(x_in, y_out);
  }

 private:
  Spectra::SparseGenMatProd<double> product_;
};

std::optional<double> sparse_spectral_radius(const SparseMatrix& m) {
  InterruptibleProduct op(m);
  const Eigen::Index n = m.rows();
  const Eigen::Index ncv = std::min<Eigen::Index>(30, n);
  // Bounded work: about 3000 restarts up to 30000 states, fewer above.
  const Eigen::Index iterations = std::max<Eigen::Index>(200, std::min<Eigen::Index>(3000, Eigen::Index{90000000} / n));
  Spectra::GenEigsSolver<InterruptibleProduct> eigs(op, 1, ncv);
  eigs.init();
  eigs.compute(Spectra::SortRule::LargestMagn, iterations, 1e-10);
  if (eigs.info() != Spectra::CompInfo::Successful) return std::nullopt;
  return eigs.eigenvalues().cwiseAbs().maxCoeff();
}

}  // namespace

StabilityReport analyse_stability(const Scenario& s) {
  StabilityReport r;
  // Rough lifted size first: beyond kMaxLiftedStates the analysis would
  // take minutes and gigabytes; say so instead.
  const std::int64_t h = s.run.step_ns;
  const std::int64_t estimate = 4 + (s.network.sensor.delay_ns + s.network.command.delay_ns) / h +
                                s.controller.model_delay_ns / h +
                                (s.actuator.cells > 0 ? s.actuator.cells : s.actuator.delay_ns / h) + 1;
  if (estimate > kMaxLiftedStates) {
    r.lifted_states = estimate;
    char note[200];
    std::snprintf(note, sizeof note,
                  "not analysed: the lifted loop has about %lld states, more than the %lld this analysis handles",
                  static_cast<long long>(estimate), static_cast<long long>(kMaxLiftedStates));
    r.note = note;
    return r;
  }
  // The sparse iteration's time grows as the cube of the states here
  // (0.12 s at 2 000, 0.82 s at 5 000, 6.2 s at 10 000, 48 s at 20 000 on
  // the 2-core CI machine): beyond about a minute, skip it and say why.
  const double estimated_s = kSparseSecondsAt10kStates * std::pow(static_cast<double>(estimate) / 1e4, 3);
  if (estimate > kDenseFallbackUpTo && estimated_s > kMaxAnalysisSeconds) {
    r.lifted_states = estimate;
    const bool cells = s.actuator.cells > 0;
    char note[400];
    std::snprintf(note, sizeof note,
                  "not analysed: the lifted loop has about %lld states (%s = %lld), and the analysis would take "
                  "about %.3g s, more than %g s (its time grows as the cube of the states; about %lld states take "
                  "a minute)",
                  static_cast<long long>(estimate), cells ? "actuator.cells" : "actuator.delay in steps",
                  static_cast<long long>(cells ? s.actuator.cells : s.actuator.delay_ns / h), estimated_s,
                  kMaxAnalysisSeconds,
                  static_cast<long long>(1e4 * std::cbrt(kMaxAnalysisSeconds / kSparseSecondsAt10kStates)));
    r.note = note;
    return r;
  }
  const SparseMatrix m = lifted_closed_loop(s);
  r.lifted_states = m.rows();
  std::optional<double> radius;
  if (m.rows() <= kDenseUpTo) {
    radius = dense_spectral_radius(m);
  } else {
    radius = sparse_spectral_radius(m);
    if (!radius && m.rows() <= kDenseFallbackUpTo) radius = dense_spectral_radius(m);
  }
  if (!radius) {
    r.note = "not analysed: with " + std::to_string(m.rows()) +
             " states, the eigenvalues of largest magnitude crowd one circle and the sparse eigenvalue iteration "
             "did not converge within its budget";
    return r;
  }
  r.analysed = true;
  r.spectral_radius = *radius;
  r.stable = r.spectral_radius < 1.0;
  return r;
}

DelayMarginReport discrete_delay_margin(const Scenario& s, std::int64_t max_steps) {
  DelayMarginReport r;
  r.scenario_delay_steps = s.actuator.delay_ns / s.run.step_ns;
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
