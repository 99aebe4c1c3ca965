// The plant's DDS-free library: the quarter car advanced over each lockstep
// interval [t_k, t_{k+1}] with the applied force u_k held constant. The
// plant is linear, so X = Xu + Xr: Xu the response to the held forces from
// X(0), stepped exactly (Xu_{k+1} = Phi Xu_k + Gamma u_k), and Xr the
// response to the road from rest. The integrators differ in Xr:
//   cvode: CVODE, the road x0(t), x0'(t) evaluated continuously in the RHS,
//          as one trajectory over the whole run: the road has no jumps at
//          the steps (the forces' jumps are all in Xu), so CVODE is never
//          restarted (restarted at every step with the force in its RHS,
//          it took 13 internal steps per step; now 1, 1.4 against 9.4 us);
//   exact: the exact discretisation of the linear plant with u held and the
//          road as the cubic Hermite interpolant of x0 and x0' at t_k and
//          t_{k+1} (x0' the interpolant's derivative), so
//            X_{k+1} = Phi X_k + Gamma u_k + sum_i R_i c_i(road samples)
//          with R_i from one expm of an augmented matrix, once. Exact for a
//          cubic road; for a smooth one the error is O(h^4) in the road.
// Throws SolverError when CVODE fails; QCAR_DEMAND guards the step order.
#pragma once

#include <array>
#include <memory>
#include <vector>

#include "common/cvode_integrator.hpp"
#include "common/samples.hpp"
#include "common/scenario.hpp"
#include "plant/exact_step.hpp"
#include "plant/quarter_car.hpp"
#include "plant/road.hpp"

namespace qcar {

class QuarterCarPlant {
 public:
  explicit QuarterCarPlant(const Scenario& scenario);

  SensorSample sample(std::int64_t step) const;
  // The road at any step, measured ahead of the car: the road is exogenous,
  // so its samples may run ahead of the state.
  RoadPreviewSample road_ahead(std::int64_t step) const;
  // The road preview to send now: every step through `last_step` not sent
  // yet, each once (sampling step k with horizon P: through k + P).
  std::vector<RoadPreviewSample> road_preview_through(std::int64_t last_step);
  void advance(const ForceSample& applied);

  std::int64_t step() const { return step_; }  // the state is X(t_step)
  // Its lead: X_k depends on the applied forces up to u_{k-1} only (no
  // direct feedthrough), so 1. The loop's cycle plant -> controller ->
  // actuator -> plant thus spans 1 + 0 + the actuator's lead steps.
  std::int64_t lead_steps() const { return 1; }
  const Vector4& state() const { return x_; }
  const QuarterCarModel& model() const { return model_; }
  // CVODE's work so far; all zero for the exact integrator.
  CvodeStatistics solver_statistics() const { return integrator_ ? integrator_->statistics() : CvodeStatistics{}; }

 private:
  TimeNs time_of(std::int64_t step) const { return step * step_ns_; }

  QuarterCarModel model_;
  std::unique_ptr<RoadProfile> road_;
  TimeNs step_ns_;
  std::int64_t step_ = 0;  // the state is X(t_step)
  Vector4 x_;
  ExactStep exact_;
  // cvode only: the road's response Xr on one CVODE trajectory, and Xu.
  std::unique_ptr<OdeRightHandSide> road_rhs_;
  std::unique_ptr<CvodeIntegrator> integrator_;
  Vector4 road_response_ = Vector4::Zero();
  Vector4 held_response_ = Vector4::Zero();
  std::int64_t previewed_through_ = -1;  // road_preview_through()'s last step
  RoadSample road_at_step_;  // the road at t_step: each step's sample, and the exact integrator's start
};

}  // namespace qcar
