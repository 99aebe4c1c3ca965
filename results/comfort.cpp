#include "results/comfort.hpp"

#include <cmath>

namespace qcar {
namespace {

constexpr double kPi = 3.14159265358979323846;
double w(double f) { return 2 * kPi * f; }

struct Biquad {
  double b2, b1, b0, a1, a0;  // (b2 s^2 + b1 s + b0) / (s^2 + a1 s + a0)
};

Biquad wk_stage(int i) {
  const double q12 = 1 / std::sqrt(2.0);
  switch (i) {
    case 0: return {1, 0, 0, w(0.4) / q12, w(0.4) * w(0.4)};
    case 1: return {0, 0, w(100) * w(100), w(100) / q12, w(100) * w(100)};
    case 2: return {0, w(12.5) * w(12.5) / w(12.5), w(12.5) * w(12.5), w(12.5) / 0.63, w(12.5) * w(12.5)};
    default: return {1, w(2.37) / 0.91, w(2.37) * w(2.37), w(3.35) / 0.91, w(3.35) * w(3.35)};
  }
}

// Controllable canonical form of one stage, as a continuous-time system.
DiscreteLinearSystem state_space(const Biquad& q) {
  Eigen::MatrixXd f(2, 2), g(2, 1), h(1, 2), j(1, 1);
  f << 0, 1, -q.a0, -q.a1;
  g << 0, 1;
  h << q.b0 - q.b2 * q.a0, q.b1 - q.b2 * q.a1;
  j << q.b2;
  return {f.sparseView(), g.sparseView(), h.sparseView(), j.sparseView()};
}

}  // namespace

double wk_gain(double f) {
  const std::complex<double> s(0, w(f));
  std::complex<double> g = 1;
  for (int i = 0; i < 4; ++i) {
    const Biquad q = wk_stage(i);
    g *= (q.b2 * s * s + q.b1 * s + q.b0) / (s * s + q.a1 * s + q.a0);
  }
  return std::abs(g);
}

WkWeightedRms::WkWeightedRms(double step_s) {
  // series() composes continuous-time systems by the same formulas.
  DiscreteLinearSystem c = state_space(wk_stage(0));
  for (int i = 1; i < 4; ++i) c = series(c, state_space(wk_stage(i)));
  const ZeroOrderHold zoh = zero_order_hold(Eigen::MatrixXd(c.f), Eigen::MatrixXd(c.g), step_s);
  // Dense from here: eight states, and push() runs for every recorded row.
  phi_ = zoh.phi;
  gamma_ = zoh.gamma.col(0);
  h_ = Eigen::MatrixXd(c.h).row(0);
  j_ = c.j.coeff(0, 0);
  state_ = Eigen::VectorXd::Zero(phi_.rows());
}

void WkWeightedRms::push(double a) {
  const double y = h_.dot(state_) + j_ * a;
  state_ = phi_ * state_ + gamma_ * a;
  sum_sq_ += y * y;
  ++count_;
}

double WkWeightedRms::rms() const { return count_ > 0 ? std::sqrt(sum_sq_ / static_cast<double>(count_)) : 0.0; }

}  // namespace qcar
