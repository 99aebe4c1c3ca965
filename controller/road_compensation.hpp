// The DBC's road term (controller.road): what its prediction of X_{k+d}
// adds for the road, beside the delay predictor (docs/road-aware-dbc.md).
//   ignore:       nothing, the paper's DBC;
//   estimate:     the road's part of the model's one-step residual, held
//                 over the horizon: S Q r_k (estimate_raw: all of it, Q = I);
//   preview:      the road known P steps ahead over the first p = min(P, d)
//                 steps of the horizon, the estimate over the rest; in
//                 real-time pacing, whatever of it has arrived.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "common/samples.hpp"
#include "controller/dbc_model.hpp"

namespace qcar {

class RoadCompensation {
 public:
  virtual ~RoadCompensation() = default;
  // Adds the road's part to `prediction`, for command k from state x,
  // measured at plant step `measured`; history.at(j) = U_{k-j}.
  virtual void add_to(Vector4& prediction, const Vector4& x, std::int64_t measured, std::int64_t k,
                      const CommandHistory& history) = 0;
  // A preview sample, while the next command is for step `next_step`.
  virtual void preview(const RoadPreviewSample&, std::int64_t /*next_step*/) {}
  virtual std::int64_t preview_steps() const { return -1; }  // -1: takes no preview
  virtual std::int64_t shortened_previews() const { return 0; }
  // The part of the term that is fed back through the loop, S Q r_k, as
  // its S Q (nullptr: none; a preview is exogenous): the linear model's.
  virtual const Matrix4* loop_gain() const { return nullptr; }
};

std::unique_ptr<RoadCompensation> make_road_compensation(const Scenario& s, const DbcModel& model,
                                                         std::size_t estimated_steps);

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

}  // namespace qcar
