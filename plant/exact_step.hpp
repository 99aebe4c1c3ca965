// The exact discretisation of the quarter car over one step h with u held
// and the road as the cubic Hermite interpolant of (x0, x0') at both ends:
//   X_{k+1} = Phi X_k + Gamma u_k + w_k,  w_k = sum_i R_i c_i(road at t_k, t_{k+1}),
// R_i = int_0^h e^{A(h-s)} s^i/i! ds W, all from one exponential of an
// augmented matrix. Exact for a cubic road; for a smooth one the error is
// O(h^4) in the road. The plant's exact integrator steps with it; w_k alone
// is the road's effect over the step, what a road-aware predictor needs.
#pragma once

#include <array>

#include "plant/quarter_car.hpp"

namespace qcar {

class ExactStep {
 public:
  ExactStep(const QuarterCarModel& model, double step_s);

  // X_{k+1} from X_k, u_k and the road at both ends of the step.
  Vector4 next(const Vector4& x, double force_N, const RoadSample& start, const RoadSample& end) const;
  // Phi X_k + Gamma u_k: the step without the road.
  Vector4 held(const Vector4& x, double force_N) const { return phi_ * x + gamma_u_ * force_N; }
  // w_k: the road's part alone.
  Vector4 road_effect(const RoadSample& start, const RoadSample& end) const;
  // int_0^h e^{A(h-s)} s^i/i! ds W, i = 0..3: X_{k+1}'s response to the
  // road's forcing W [x0; x0'] = s^i/i! [x0; x0'] over the step.
  const Eigen::Matrix<double, 4, 2>& road_response(std::size_t i) const { return road_response_.at(i); }

 private:
  // Adds w_k to `x`, term by term (the order the plant's numbers have always had).
  void add_road(Vector4& x, const RoadSample& start, const RoadSample& end) const;

  double step_s_;
  Matrix4 phi_;
  Vector4 gamma_u_;
  // Response of X(h) to the road forcing W [x0; x0'] of each monomial
  // s^i / i! (i = 0..3) over the step.
  std::array<Eigen::Matrix<double, 4, 2>, 4> road_response_;
};

}  // namespace qcar
