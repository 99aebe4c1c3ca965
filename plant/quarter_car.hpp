// 2-DOF quarter car (m1 wheel, m2 body), state X = [x1, x2, x1', x2'] in m, m/s:
//   m1 x1'' = -(k1+k2) x1 + k2 x2 - (b1+b2) x1' + b2 x2' + k1 x0 + b1 x0' - u
//   m2 x2'' =  k2 x1 - k2 x2 + b2 x1' - b2 x2' + u
// i.e. dX/dt = A X + B u + W [x0, x0']^T, with u the applied actuator force
// in N (pushing the body up and the wheel down) and x0 the road height.
#pragma once

#include <Eigen/Dense>

#include "common/linear.hpp"
#include "common/scenario.hpp"

namespace qcar {

struct RoadSample {
  double height_m = 0;         // x0
  double vertical_speed = 0;   // x0', m/s
};

class QuarterCarModel {
 public:
  explicit QuarterCarModel(const VehicleParams& params);

  const Matrix4& a() const { return a_; }
  const Vector4& b() const { return b_; }
  const Eigen::Matrix<double, 4, 2>& w() const { return w_; }
  const VehicleParams& params() const { return params_; }

  Vector4 derivatives(const Vector4& x, double force_N, const RoadSample& road) const {
    return a_ * x + b_ * force_N + w_ * Eigen::Vector2d(road.height_m, road.vertical_speed);
  }

  // Derived outputs recorded per row.
  double body_acceleration(const Vector4& x, double force_N) const;  // m/s^2
  double tire_load(const Vector4& x, const RoadSample& road) const;   // dynamic part, N
  static double suspension_travel(const Vector4& x) { return x(1) - x(0); }

 private:
  VehicleParams params_;
  Matrix4 a_;
  Vector4 b_;
  Eigen::Matrix<double, 4, 2> w_;
};

}  // namespace qcar
