// Transport-delay actuator. The delay is the first-order hyperbolic PDE
//   u_t(x, t) = u_x(x, t),  x in [0, D],  u(D, t) = U(t),  output u(0, t) = U(t - D),
// discretised on N cells (default N = d = D/h) and stepped with the upwind
// scheme at Courant number c = N / (d m) using m sub-steps per lockstep step.
// At c = 1 the scheme is an exact shift: u_k = U_{k-d}, with U_j = 0 for j < 0.
// For c < 1 upwind adds numerical diffusion (dx/2)(1 - c).
//
// Optional, off by default:
//   lag tau:   tau y' = v - y for the delayed force v; the force applied over
//              [t_k, t_{k+1}) is the exact mean of y over that interval, so the
//              lag adds no hidden step of delay and preserves the impulse.
//   limit L:   the applied force is clamped to [-L, L].
// With D = 0 the command passes straight through: u_k = U_k.
#pragma once

#include <functional>

#include <vector>

#include <Eigen/Dense>
#include <cstdint>

#include "common/linear.hpp"
#include "common/samples.hpp"
#include "common/scenario.hpp"

namespace qcar {

class TransportDelayActuator {
 public:
  TransportDelayActuator(const ActuatorConfig& config, TimeNs step_ns);

  // U_k in, u_k out (same step and time stamp).
  ForceSample apply(const ForceSample& command);
  // u at `step` (at or after next_step()) were every command from next_step()
  // on zero, the actuator unchanged: bit for bit what apply() gives there if
  // step - lead_steps() < next_step() (the commands to come cannot reach
  // the outlet by then). A pipelined actuator publishes these ahead.
  double force_ahead(std::int64_t step) const;

  std::int64_t delay_steps() const { return delay_steps_; }
  std::int64_t next_step() const { return next_step_; }  // the step apply() takes next
  // Its lead: u_k depends on the commands up to U_{k - lead} only. The exact
  // shift has lead d; on the upwind grid a command crosses at most one cell
  // per sub-step, so it first reaches the outlet floor(N / m) steps later
  // (N cells, m sub-steps per step); 0 when D = 0. The lag and the limit
  // keep it (the lag's mean takes the delayed force at once).
  std::int64_t lead_steps() const { return delay_steps_ > 0 ? cells_ / substeps_ : 0; }  // actuator_lead_steps()
  std::int64_t substeps() const { return substeps_; }
  double courant() const { return courant_; }

  // The unsaturated actuator as s' = F s + G U, u = H s + J U, obtained by
  // applying the step map to unit vectors (the map is linear without the limit).
  // `between_columns`, when given, is called before each column of a fine
  // grid's model (O(n^2) steps of O(n)): it may throw to abandon a long build.
  DiscreteLinearSystem linear_model(const std::function<void()>& between_columns = {}) const;

 private:
  // One lockstep step of the unsaturated actuator on state [nodes, lag].
  double step_state(Eigen::VectorXd& state, double command_N) const;

  std::int64_t delay_steps_;
  std::int64_t cells_;
  std::int64_t substeps_;
  double courant_;
  bool exact_shift_;
  bool has_lag_;
  double lag_decay_ = 0;  // e^{-h/tau}
  double lag_mean_ = 0;   // (tau/h)(1 - e^{-h/tau})
  double limit_N_;
  Eigen::VectorXd state_;
  // The default grid's fast path: the cells as a ring (oldest at head), and the lag's state.
  std::vector<double> ring_;
  std::size_t ring_head_ = 0;
  double lag_state_ = 0;
  double lag(double& y, double delayed) const;  // first-order lag over one step
  std::int64_t next_step_ = 0;
};

}  // namespace qcar
