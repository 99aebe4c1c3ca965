// The plant participant: the quarter car integrated by CVODE over each
// lockstep interval [t_k, t_{k+1}] with the applied force u_k held constant
// and the road x0(t), x0'(t) evaluated continuously inside the RHS.
//   sample(k): X(t_k) and the road at t_k
//   advance(u_k):    X(t_k) -> X(t_{k+1}), u_k stamped with step k
// Throws SolverError when CVODE fails; QCAR_DEMAND guards the step order.
#pragma once

#include <memory>

#include "common/cvode_integrator.hpp"
#include "common/samples.hpp"
#include "common/scenario.hpp"
#include "plant/quarter_car.hpp"
#include "plant/road.hpp"

namespace qcar {

class QuarterCarPlant {
 public:
  explicit QuarterCarPlant(const Scenario& scenario);

  SensorSample sample(std::int64_t step) const;
  void advance(const ForceSample& applied);

  std::int64_t step() const { return step_; }  // the state is X(t_step)
  const Vector4& state() const { return x_; }
  const QuarterCarModel& model() const { return model_; }

 private:
  TimeNs time_of(std::int64_t step) const { return step * step_ns_; }

  QuarterCarModel model_;
  std::unique_ptr<RoadProfile> road_;
  CvodeIntegrator integrator_;
  TimeNs step_ns_;
  std::int64_t step_ = 0;  // the state is X(t_step)
  Vector4 x_;
};

}  // namespace qcar
