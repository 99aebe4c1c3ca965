// Control laws, U_k in N from the received state X_k:
//   passive: U = 0
//   sfc:     U = K X
//   dbc:     U = K [ e^{A D} X(t) + z(t) ],  z(t) = int_{t-D}^{t} e^{A(t-tau)} B U(tau) dtau
// D is the controller's model of the delay (controller.model_delay), not
// the actuator's real one. z is evaluated in one of two forms:
//   exact: z_k = sum_{j=1..d} e^{A(j-1)h} Gamma U_{k-j},  Gamma = int_0^h e^{As} ds B
//   ode:   dz/dt = A z + B U(t) - e^{AD} B U(t-D), integrated by CVODE (the paper's form)
// Both assume U piecewise constant over steps and U_j = 0 for j < 0.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <vector>

#include "common/linear.hpp"
#include "common/samples.hpp"
#include "common/scenario.hpp"

namespace qcar {

class Controller {
 public:
  virtual ~Controller() = default;
  virtual ForceSample command(const SensorSample& sensor) = 0;
  // controller.road = "preview": the road at a coming step. Before command(k)
  // it must have had steps k .. k + preview_steps().
  virtual void preview(const RoadPreviewSample&) {}
  virtual std::int64_t preview_steps() const { return -1; }  // -1: takes no preview
  // In real-time pacing: the commands whose preview had not all arrived (the estimate covered the rest).
  virtual std::int64_t shortened_previews() const { return 0; }
  // Its lead: U_k depends on X_k itself (direct feedthrough), so 0.
  std::int64_t lead_steps() const { return 0; }
  // The control law as a discrete linear system from X_k to U_k.
  virtual DiscreteLinearSystem linear_model() const = 0;
  // z_k used by the last command (zero for laws without a predictor).
  virtual Vector4 predictor_state() const { return Vector4::Zero(); }
};

std::unique_ptr<Controller> make_controller(const Scenario& scenario);

// The DBC's road estimate, as summary.json names it: none without one (not
// the DBC, controller.road = ignore, or a preview over the whole horizon).
struct RoadEstimator {
  const char* key;     // controller.road's form: estimate or estimate_raw
  const char* method;  // in words
  std::int64_t steps;  // the horizon's steps it covers (in real-time pacing, at least)
};
std::optional<RoadEstimator> road_estimator(const Scenario& scenario);

// Fixed-capacity history of past commands: at(j) is U_{k-j}, j = 1..capacity.
class CommandHistory {
 public:
  explicit CommandHistory(std::size_t capacity) : values_(capacity, 0.0) {}
  double at(std::size_t j) const { return values_[(newest_ + values_.size() - (j - 1)) % values_.size()]; }
  void push(double u) {
    if (values_.empty()) return;
    newest_ = (newest_ + 1) % values_.size();
    values_[newest_] = u;
  }
  std::size_t capacity() const { return values_.size(); }

 private:
  std::vector<double> values_;
  std::size_t newest_ = 0;
};

// The previewed road's part of the prediction of X_{k+d},
//   sum_{i<p} Phi^{d-1-i} w_{k+i},  p <= d = phi_powers.size(),
// phi_powers[j] = Phi^j and w(j) the road's effect over step j (from the
// road samples at t_j and t_{j+1}; docs/road-aware-dbc.md).
Vector4 previewed_road_term(const std::vector<Matrix4>& phi_powers, std::size_t p, std::int64_t k,
                            const std::function<Vector4(std::int64_t)>& w);

// controller.road = "estimate": the road's part of the one-step residual
// r_k = X_k - Phi X_{k-1} - Gamma U_{k-1-d} is Q r_k, Q = I - Gamma l^T.
// l^T r is r's coordinate along Gamma (the actuator's one-step input) in the
// basis {Gamma, R_0, R_1, R_2}, R_i the response to the road's forcing
// s^i/i! over the step (the road acts on the wheel only, B on both masses):
// an error of the applied force, whatever its cause (a wrong delay, a late
// sample), lies along Gamma and Q removes it, Q Gamma = 0, while Q R_i = R_i
// keeps a road quadratic over the step whole (docs/road-aware-dbc.md).
Matrix4 road_part_of_residual(const VehicleParams& vehicle, double step_s);

// The exact predictor term for piecewise-constant U,
//   z_k = sum_{j=1..d} Phi^{j-1} Gamma U_{k-j},
// updated in O(1) per step, whatever d:
//   z_{k+1} = Phi z_k + Gamma U_k - Phi^d Gamma U_{k-d}.
// Phi is the passive vehicle's (spectral radius <= 1), so rounding errors
// do not grow; naive_sum() is the definition, for checks.
class ExactPredictor {
 public:
  ExactPredictor(const Matrix4& phi, const Vector4& gamma, std::size_t delay_steps);
  const Vector4& value() const { return z_; }  // z_k
  void push(double u);                          // U_k: advances to z_{k+1}
  Vector4 naive_sum() const;
  std::size_t delay_steps() const { return history_.capacity(); }
  const std::vector<Vector4>& kernel() const { return kernel_; }  // Phi^{j-1} Gamma, j = 1..d
  const Matrix4& phi_to_d() const { return phi_to_d_; }          // Phi^d

 private:
  Matrix4 phi_;
  Vector4 gamma_;
  CommandHistory history_;
  std::vector<Vector4> kernel_;
  Matrix4 phi_to_d_;
  Vector4 phi_to_d_gamma_;
  Vector4 z_ = Vector4::Zero();
};

}  // namespace qcar
