#include "controller/controller.hpp"

#include <algorithm>
#include <optional>
#include <vector>

#include "common/errors.hpp"
#include "controller/delay_predictor.hpp"
#include "controller/road_compensation.hpp"

namespace qcar {
namespace {

using RowVector4 = Eigen::Matrix<double, 1, 4>;


class PassiveController final : public Controller {
 public:
  ForceSample command(const SensorSample& x) override { return {x.step, x.time_ns, 0.0}; }
  DiscreteLinearSystem linear_model() const override { return memoryless(RowVector4::Zero()); }
};

class StateFeedbackController final : public Controller {
 public:
  explicit StateFeedbackController(const RowVector4& gain) : gain_(gain) {}
  ForceSample command(const SensorSample& x) override {
    return {x.step, x.time_ns, gain_ * Eigen::Map<const Vector4>(x.state.data())};
  }
  DiscreteLinearSystem linear_model() const override { return memoryless(gain_); }

 private:
  RowVector4 gain_;
};

// U_k = K [ e^{A D} X_k + z_k + road term ]: the delay predictor's z
// (controller/delay_predictor.hpp) and the road term
// (controller/road_compensation.hpp), over one history of U.
class BacksteppingController final : public Controller {
 public:
  explicit BacksteppingController(const Scenario& s)
      : gain_(Eigen::Map<const RowVector4>(s.controller.gain.data())),
        model_(s),
        predictor_(make_delay_predictor(s.controller, model_)),
        road_(make_road_compensation(s, model_, estimated_steps(s))),
        transition_(predictor_->exact().phi_to_d()),  // e^{A D} as Phi^d, consistent with the kernel
        commands_(model_.delay_steps + 1) {}

  ForceSample command(const SensorSample& x) override {
    QCAR_DEMAND(x.step == next_step_);
    const Vector4 z = predictor_->value();
    last_z_ = z;
    const Eigen::Map<const Vector4> state(x.state.data());
    const std::int64_t measured = x.measured_step == kMeasuredAtStep ? x.step : x.measured_step;
    Vector4 prediction = transition_ * state + z;
    road_->add_to(prediction, state, measured, x.step, commands_);
    const double u = gain_ * prediction;
    predictor_->advance(u, x.step, commands_);
    commands_.push(u);
    ++next_step_;
    return {x.step, x.time_ns, u};
  }

  // States: U_{k-1}, ..., U_{k-d} (a shift register); U_k = h c + j X. The
  // ODE form is the same map (to tolerance). With the road estimate the
  // register reaches back to U_{k-1-d} and X_{k-1} is a state too.
  DiscreteLinearSystem linear_model() const override {
    const Eigen::Index d = static_cast<Eigen::Index>(model_.delay_steps);
    const Matrix4* estimate = road_->loop_gain();  // S Q
    const Eigen::Index commands = estimate != nullptr ? d + 1 : d;
    const Eigen::Index n = commands + (estimate != nullptr ? 4 : 0);
    RowVector4 j = gain_ * transition_;
    Eigen::RowVectorXd h = Eigen::RowVectorXd::Zero(n);
    const ExactPredictor& exact = predictor_->exact();
    for (Eigen::Index i = 0; i < d; ++i) h(i) = gain_ * exact.kernel()[static_cast<std::size_t>(i)];
    if (estimate != nullptr) {  // + K S Q (X_k - Phi X_{k-1} - Gamma U_{k-1-d})
      j += gain_ * *estimate;
      h(d) = -(gain_ * *estimate * model_.gamma)(0);
      h.segment<4>(d + 1) = -gain_ * *estimate * model_.phi;
    }
    DiscreteLinearSystem sys{SparseMatrix(n, n), SparseMatrix(n, 4), h.sparseView(0.0, 0.0), j.sparseView(0.0, 0.0)};
    std::vector<Eigen::Triplet<double>> f, g;
    if (commands > 0) {
      for (Eigen::Index i = 0; i < n; ++i) f.emplace_back(0, i, h(i));
      for (Eigen::Index i = 1; i < commands; ++i) f.emplace_back(i, i - 1, 1.0);
      for (Eigen::Index c = 0; c < 4; ++c) g.emplace_back(0, c, j(c));
    }
    if (estimate != nullptr)
      for (Eigen::Index c = 0; c < 4; ++c) g.emplace_back(commands + c, c, 1.0);
    sys.f.setFromTriplets(f.begin(), f.end());
    sys.g.setFromTriplets(g.begin(), g.end());
    return sys;
  }

  Vector4 predictor_state() const override { return last_z_; }
  void preview(const RoadPreviewSample& r) override { road_->preview(r, next_step_); }
  std::int64_t preview_steps() const override { return road_->preview_steps(); }
  std::int64_t shortened_previews() const override { return road_->shortened_previews(); }

 private:
  static std::size_t estimated_steps(const Scenario& s) {
    const auto estimator = road_estimator(s);
    return estimator ? static_cast<std::size_t>(estimator->steps) : 0;
  }

  RowVector4 gain_;
  DbcModel model_;
  std::unique_ptr<DelayPredictor> predictor_;
  std::unique_ptr<RoadCompensation> road_;
  Matrix4 transition_;
  CommandHistory commands_;  // U_{k-1} .. U_{k-1-d}, the one history both parts read
  Vector4 last_z_ = Vector4::Zero();  // z used by the last command
  std::int64_t next_step_ = 0;
};

}  // namespace

std::optional<RoadEstimator> road_estimator(const Scenario& s) {
  if (s.controller.type != ControllerType::kDbc) return std::nullopt;
  const std::int64_t d = s.controller.model_delay_ns / s.run.step_ns;
  RoadEstimator estimator{"estimate",
                          "the road's part of the one-step residual of the model: its component along the "
                          "actuator's input direction removed",
                          d};
  switch (s.controller.road) {
    case RoadTerm::kIgnore: return std::nullopt;
    case RoadTerm::kEstimateRaw:
      estimator = {"estimate_raw", "the one-step residual of the model, all of it taken for road", d};
      break;
    case RoadTerm::kEstimate: break;
    case RoadTerm::kPreview: estimator.steps = d - std::min(d, road_preview_steps(s)); break;
  }
  if (estimator.steps == 0) return std::nullopt;
  return estimator;
}

std::unique_ptr<Controller> make_controller(const Scenario& s) {
  switch (s.controller.type) {
    case ControllerType::kPassive: return std::make_unique<PassiveController>();
    case ControllerType::kSfc:
      return std::make_unique<StateFeedbackController>(Eigen::Map<const RowVector4>(s.controller.gain.data()));
    case ControllerType::kDbc: return std::make_unique<BacksteppingController>(s);
  }
  QCAR_DEMAND(false);
  return nullptr;
}

}  // namespace qcar
