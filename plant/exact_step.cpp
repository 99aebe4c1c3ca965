#include "plant/exact_step.hpp"

#include "common/linear.hpp"

namespace qcar {

ExactStep::ExactStep(const QuarterCarModel& model, double step_s) : step_s_(step_s) {
  // d/ds [X; v0; v1; v2; v3] = [[A, I, 0, 0, 0], [0, 0, I, 0, 0], [0, 0, 0, I, 0], [0, 0, 0, 0, I], 0]:
  // v0(s) = sum_i v_i(0) s^i/i! forces X, and block (0, i+1) of the
  // exponential is int_0^h e^{A(h-s)} s^i/i! ds.
  constexpr int n = 4, blocks = 5;
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(n * blocks, n * blocks);
  m.topLeftCorner(n, n) = model.a();
  for (int b = 0; b + 1 < blocks; ++b) m.block(n * b, n * (b + 1), n, n) = Matrix4::Identity();
  const Eigen::MatrixXd e = matrix_exponential(m * step_s);
  phi_ = e.topLeftCorner(n, n);
  gamma_u_ = e.block(0, n, n, n) * model.b();  // int_0^h e^{A(h-s)} ds B
  for (int i = 0; i < 4; ++i) road_response_[static_cast<std::size_t>(i)] = e.block(0, n * (i + 1), n, n) * model.w();
}

Vector4 ExactStep::next(const Vector4& x, double force_N, const RoadSample& start, const RoadSample& end) const {
  Vector4 next = held(x, force_N);
  add_road(next, start, end);
  return next;
}

Vector4 ExactStep::road_effect(const RoadSample& start, const RoadSample& end) const {
  Vector4 w = Vector4::Zero();
  add_road(w, start, end);
  return w;
}

void ExactStep::add_road(Vector4& x, const RoadSample& r0, const RoadSample& r1) const {
  const double h = step_s_;
  // x0(s) = a0 + a1 s + a2 s^2 + a3 s^3 through (x0, x0') at both ends; the
  // forcing W [x0; x0'] is then sum_i s^i/i! W [i! a_i; (i+1)! a_{i+1}].
  const double dy = (r1.height_m - r0.height_m) / h;
  const double a[5] = {r0.height_m, r0.vertical_speed, (3 * dy - 2 * r0.vertical_speed - r1.vertical_speed) / h,
                       (-2 * dy + r0.vertical_speed + r1.vertical_speed) / (h * h), 0.0};
  constexpr double factorial[5] = {1, 1, 2, 6, 24};
  for (std::size_t i = 0; i < 4; ++i)
    x += road_response_[i] * Eigen::Vector2d(factorial[i] * a[i], factorial[i + 1] * a[i + 1]);
}

}  // namespace qcar
