// Control laws, U_k in N from the received state X_k:
//   passive: U = 0
//   sfc:     U = K X
//   dbc:     U = K [ e^{A D} X(t) + z(t) ],  z(t) = int_{t-D}^{t} e^{A(t-tau)} B U(tau) dtau
// D is the controller's model of the delay (controller.model_delay), not
// the actuator's real one. The DBC is two strategies over one history of
// U: the delay predictor z, exact or by ODE (controller/delay_predictor.hpp),
// and the road term (controller/road_compensation.hpp).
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

}  // namespace qcar
