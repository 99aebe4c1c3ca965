// The DBC's predictor term, z(t) = int_{t-D}^{t} e^{A(t-tau)} B U(tau) dtau,
// in one of two forms (controller.predictor):
//   exact: z_k = sum_{j=1..d} e^{A(j-1)h} Gamma U_{k-j},  Gamma = int_0^h e^{As} ds B
//   ode:   dz/dt = A z + B U(t) - e^{AD} B U(t-D), integrated by CVODE (the paper's form)
// Both assume U piecewise constant over steps and U_j = 0 for j < 0, and
// read U_{k-d} from the DBC's one history of commands.
#pragma once

#include <memory>
#include <vector>

#include "controller/dbc_model.hpp"

namespace qcar {

// The exact form for piecewise-constant U,
//   z_k = sum_{j=1..d} Phi^{j-1} Gamma U_{k-j},
// updated in O(1) per step, whatever d:
//   z_{k+1} = Phi z_k + Gamma U_k - Phi^d Gamma U_{k-d}.
// Phi is the passive vehicle's (spectral radius <= 1), so rounding errors
// do not grow; naive_sum() is the definition, for checks.
class ExactPredictor {
 public:
  ExactPredictor(const Matrix4& phi, const Vector4& gamma, std::size_t delay_steps);
  const Vector4& value() const { return z_; }  // z_k
  // U_k, and U_{k-d} (0 before step d): advances to z_{k+1}.
  void push(double u, double u_d_steps_before);
  // The sum itself, from history.at(j) = U_{k-j}, j = 1..d.
  Vector4 naive_sum(const CommandHistory& history) const;
  std::size_t delay_steps() const { return kernel_.size(); }
  const std::vector<Vector4>& kernel() const { return kernel_; }  // Phi^{j-1} Gamma, j = 1..d
  const Matrix4& phi_to_d() const { return phi_to_d_; }          // Phi^d

 private:
  Matrix4 phi_;
  Vector4 gamma_;
  std::vector<Vector4> kernel_;
  Matrix4 phi_to_d_;
  Vector4 phi_to_d_gamma_;
  Vector4 z_ = Vector4::Zero();
};

class DelayPredictor {
 public:
  virtual ~DelayPredictor() = default;
  // z at the next step to command.
  virtual Vector4 value() const = 0;
  // U_k, commanded at step k; history.at(j) = U_{k-j}, U_k not in it yet.
  virtual void advance(double u, std::int64_t step, const CommandHistory& history) = 0;
  // As a linear map of the commands: z_k = sum_j kernel()[j-1] U_{k-j}
  // (the ODE form is the same map to its tolerance), and e^{AD} = Phi^d.
  virtual const ExactPredictor& exact() const = 0;
};

std::unique_ptr<DelayPredictor> make_delay_predictor(const ControllerConfig& config, const DbcModel& model);

}  // namespace qcar
