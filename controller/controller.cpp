#include "controller/controller.hpp"

#include <algorithm>
#include <optional>
#include <vector>

#include "common/cvode_integrator.hpp"
#include "common/errors.hpp"
#include "plant/exact_step.hpp"
#include "plant/quarter_car.hpp"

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

// The paper's ODE for z over one step with U_k and U_{k-d} held.
class PredictorRightHandSide final : public OdeRightHandSide {
 public:
  PredictorRightHandSide(const Matrix4& a, const Vector4& forcing) : a_(a), forcing_(forcing) {}
  void derivatives(double, const double* z, double* dzdt) const override {
    Eigen::Map<Vector4> out(dzdt);
    out = a_ * Eigen::Map<const Vector4>(z) + forcing_;
  }

 private:
  const Matrix4& a_;
  Vector4 forcing_;
};

class BacksteppingController final : public Controller {
 public:
  explicit BacksteppingController(const Scenario& s)
      : gain_(Eigen::Map<const RowVector4>(s.controller.gain.data())),
        a_(QuarterCarModel(s.vehicle).a()),
        b_(QuarterCarModel(s.vehicle).b()),
        step_s_(to_seconds(s.run.step_ns)),
        delay_steps_(static_cast<std::size_t>(s.controller.model_delay_ns / s.run.step_ns)),
        form_(s.controller.predictor),
        exact_(make_exact(a_, b_, step_s_, delay_steps_)),
        history_(delay_steps_),
        transition_(exact_.phi_to_d()),  // e^{A D} as Phi^d, consistent with the kernel
        preview_steps_(s.controller.road == RoadTerm::kPreview ? s.controller.preview_ns / s.run.step_ns : -1),
        previewed_(static_cast<std::size_t>(std::clamp<std::int64_t>(preview_steps_, 0,
                                                                      static_cast<std::int64_t>(delay_steps_)))),
        estimate_steps_(estimated_steps(s)),
        road_part_(estimate_steps_ > 0 && s.controller.road != RoadTerm::kEstimateRaw
                       ? road_part_of_residual(s.vehicle, step_s_)
                       : Matrix4::Identity()),
        estimate_road_(estimate_steps_ > 0),
        realtime_preview_(preview_steps_ >= 0 && s.run.realtime),
        road_(s.controller.road),
        commands_(delay_steps_ + 1) {
    const ZeroOrderHold zoh = zero_order_hold(a_, b_, step_s_);
    phi_ = zoh.phi;
    gamma_ = zoh.gamma;
    // S = sum_{i<e} Phi^i: a disturbance w per step, held for the last e
    // steps of the horizon, moves X_{k+d} by S w (e = d without preview).
    Matrix4 power = Matrix4::Identity();
    Matrix4 horizon_sum = Matrix4::Zero();
    for (std::size_t i = 0; i < estimate_steps_; ++i, power = power * phi_) horizon_sum += power;
    horizon_sum_ = horizon_sum * road_part_;  // S Q: the road term is S Q r_k
    if (preview_steps_ >= 0) {
      road_step_.emplace(QuarterCarModel(s.vehicle), step_s_);
      power = Matrix4::Identity();
      for (std::size_t i = 0; i < delay_steps_; ++i, power = power * phi_) phi_powers_.push_back(power);
      // On the wall clock the previewed part varies per step: S_e for every e = 0..d.
      if (realtime_preview_) {
        estimate_sums_.assign(1, Matrix4::Zero());
        Matrix4 sum = Matrix4::Zero();
        for (std::size_t e = 1; e <= delay_steps_; ++e)
          estimate_sums_.push_back((sum += phi_powers_[e - 1]) * road_part_);
      }
    }
    if (form_ == PredictorForm::kOde)
      integrator_ = std::make_unique<CvodeIntegrator>(
          a_, CvodeSettings{s.controller.rtol, s.controller.atol, 100000});
  }

  ForceSample command(const SensorSample& x) override {
    QCAR_DEMAND(x.step == next_step_);
    if (form_ == PredictorForm::kExact) z_ = exact_.value();
    last_z_ = z_;
    const Eigen::Map<const Vector4> state(x.state.data());
    const std::int64_t measured = x.measured_step == kMeasuredAtStep ? x.step : x.measured_step;
    Vector4 prediction = transition_ * state + z_;
    if (realtime_preview_) {
      prediction += arrived_road(state, measured, x.step);
    } else {
      if (estimate_road_) prediction += road_correction(state, measured);
      if (preview_steps_ >= 0) prediction += previewed_road(x.step);
    }
    const double u = gain_ * prediction;
    if (estimate_road_ || realtime_preview_) commands_.push(u);
    if (form_ == PredictorForm::kExact) {
      exact_.push(u);
    } else {
      const double oldest = delay_steps_ > 0 ? history_.at(delay_steps_) : u;
      const Vector4 forcing = b_ * u - transition_ * b_ * oldest;
      const double t0 = static_cast<double>(x.step) * step_s_;
      integrator_->integrate(PredictorRightHandSide(a_, forcing), t0, t0 + step_s_, z_.data());
      history_.push(u);
    }
    ++next_step_;
    return {x.step, x.time_ns, u};
  }

  // States: U_{k-1}, ..., U_{k-d} (a shift register); U_k = h c + j X. The
  // ODE form is the same map (to tolerance). With the road estimate the
  // register reaches back to U_{k-1-d} and X_{k-1} is a state too.
  DiscreteLinearSystem linear_model() const override {
    const Eigen::Index d = static_cast<Eigen::Index>(delay_steps_);
    const Eigen::Index commands = estimate_road_ ? d + 1 : d;
    const Eigen::Index n = commands + (estimate_road_ ? 4 : 0);
    RowVector4 j = gain_ * transition_;
    Eigen::RowVectorXd h = Eigen::RowVectorXd::Zero(n);
    for (Eigen::Index i = 0; i < d; ++i) h(i) = gain_ * exact_.kernel()[static_cast<std::size_t>(i)];
    if (estimate_road_) {  // + K S Q (X_k - Phi X_{k-1} - Gamma U_{k-1-d}), horizon_sum_ = S Q
      j += gain_ * horizon_sum_;
      h(d) = -(gain_ * horizon_sum_ * gamma_)(0);
      h.segment<4>(d + 1) = -gain_ * horizon_sum_ * phi_;
    }
    DiscreteLinearSystem sys{SparseMatrix(n, n), SparseMatrix(n, 4), h.sparseView(0.0, 0.0), j.sparseView(0.0, 0.0)};
    std::vector<Eigen::Triplet<double>> f, g;
    if (commands > 0) {
      for (Eigen::Index i = 0; i < n; ++i) f.emplace_back(0, i, h(i));
      for (Eigen::Index i = 1; i < commands; ++i) f.emplace_back(i, i - 1, 1.0);
      for (Eigen::Index c = 0; c < 4; ++c) g.emplace_back(0, c, j(c));
    }
    if (estimate_road_)
      for (Eigen::Index c = 0; c < 4; ++c) g.emplace_back(commands + c, c, 1.0);
    sys.f.setFromTriplets(f.begin(), f.end());
    sys.g.setFromTriplets(g.begin(), g.end());
    return sys;
  }

  Vector4 predictor_state() const override { return last_z_; }

  void preview(const RoadPreviewSample& r) override {
    // Stale, or past the horizon: never needed (this also bounds the memory).
    if (preview_steps_ < 0 || r.step < next_step_ || r.step > next_step_ + preview_steps_) return;
    previews_[r.step] = RoadSample{r.road_height_m, r.road_vertical_speed};
  }
  std::int64_t preview_steps() const override { return preview_steps_; }
  std::int64_t shortened_previews() const override { return shortened_previews_; }

 private:
  // controller.road = "estimate" (docs/road-aware-dbc.md): what the model
  // misses over the last step, r_k = X_k - Phi X_{k-1} - Gamma u_{k-1} with
  // u_{k-1} = U_{k-1-d} (the modelled delay); its road part Q r_k (all of
  // it, Q = I, with estimate_raw) held over the horizon: S Q r_k, with
  // horizon_sum_ = S Q. None before the second sample.
  Vector4 road_correction(const Vector4& x, std::int64_t measured_step) {
    return horizon_sum_ * residual(x, measured_step);
  }

  // r_k; remembers X_k for the next one. The estimate takes a residual only
  // from two samples measured one step apart: a held sample (a late one
  // behind it) or a jump past lost ones would compare states that are not,
  // so then it keeps the last residual. estimate_raw takes every pair, as
  // it always did. Zero before the second sample.
  Vector4 residual(const Vector4& x, std::int64_t measured_step) {
    const bool one_step_apart = road_ == RoadTerm::kEstimateRaw ? next_step_ > 0
                                                                : next_step_ > 0 && measured_step == previous_measured_ + 1;
    if (one_step_apart) residual_ = x - phi_ * previous_x_ - gamma_ * commands_.at(delay_steps_ + 1);
    previous_x_ = x;
    previous_measured_ = measured_step;
    return residual_;
  }

  // controller.road = "preview": sum_{i<p} Phi^{d-1-i} w_{k+i} from the
  // road samples at steps k .. k + p, p = min(P, d).
  Vector4 previewed_road(std::int64_t k) {
    const auto road = [&](std::int64_t j) {
      const auto it = previews_.find(j);
      if (it == previews_.end())
        throw ProtocolError("the road preview for step " + std::to_string(j) + " had not arrived by step " +
                            std::to_string(k));
      return it->second;
    };
    const Vector4 term = previewed_road_term(phi_powers_, previewed_, k, [&](std::int64_t j) {
      return road_step_->road_effect(road(j), road(j + 1));
    });
    previews_.erase(previews_.begin(), previews_.lower_bound(k + 1));
    return term;
  }

  // Real-time pacing: the previews that have arrived, contiguous from k, for
  // q <= p steps, and the estimate over the other d - q.
  Vector4 arrived_road(const Vector4& x, std::int64_t measured_step, std::int64_t k) {
    const Vector4 r = residual(x, measured_step);
    std::size_t q = 0;
    while (q < previewed_ && previews_.count(k + static_cast<std::int64_t>(q)) > 0 &&
           previews_.count(k + static_cast<std::int64_t>(q) + 1) > 0)
      ++q;
    if (q < previewed_) ++shortened_previews_;
    Vector4 term = estimate_sums_[delay_steps_ - q] * r;
    term += previewed_road_term(phi_powers_, q, k, [&](std::int64_t j) {
      return road_step_->road_effect(previews_.at(j), previews_.at(j + 1));
    });
    previews_.erase(previews_.begin(), previews_.lower_bound(k + 1));
    return term;
  }

  static std::size_t estimated_steps(const Scenario& s) {
    const auto estimator = road_estimator(s);
    return estimator ? static_cast<std::size_t>(estimator->steps) : 0;
  }

  static ExactPredictor make_exact(const Matrix4& a, const Vector4& b, double h, std::size_t d) {
    const ZeroOrderHold zoh = zero_order_hold(a, b, h);
    return ExactPredictor(zoh.phi, zoh.gamma, d);
  }

  RowVector4 gain_;
  Matrix4 a_;
  Vector4 b_;
  double step_s_;
  std::size_t delay_steps_;
  PredictorForm form_;
  ExactPredictor exact_;
  CommandHistory history_;  // the ODE form's U_{k-d}
  Matrix4 transition_;
  Vector4 z_ = Vector4::Zero();       // z at the next step to command
  Vector4 last_z_ = Vector4::Zero();  // z used by the last command
  std::unique_ptr<CvodeIntegrator> integrator_;
  std::int64_t next_step_ = 0;
  std::int64_t preview_steps_;  // P in steps; -1 without preview
  std::size_t previewed_;       // p = min(P, d): the horizon's previewed steps
  std::size_t estimate_steps_;  // the rest, held at the estimate (all of it with road = estimate)
  Matrix4 road_part_;           // Q, the road's part of the residual: I with estimate_raw
  bool estimate_road_;
  bool realtime_preview_;  // the preview on the wall clock: whatever has arrived
  RoadTerm road_;
  std::vector<Matrix4> estimate_sums_;  // realtime_preview_: S_e = sum_{i<e} Phi^i, e = 0..d
  std::int64_t shortened_previews_ = 0;  // commands that had less than p steps of preview
  std::optional<ExactStep> road_step_;  // w_j from two road samples
  std::vector<Matrix4> phi_powers_;     // Phi^0 .. Phi^{d-1}
  std::map<std::int64_t, RoadSample> previews_;  // by step, k .. k + P
  Matrix4 phi_, horizon_sum_;
  Vector4 gamma_;
  CommandHistory commands_;  // U_{k-1} .. U_{k-1-d}: the estimate's u_{k-1}
  Vector4 previous_x_ = Vector4::Zero();
  std::int64_t previous_measured_ = -1;  // the step previous_x_ was measured at
  Vector4 residual_ = Vector4::Zero();   // the last residual taken
};

}  // namespace

Vector4 previewed_road_term(const std::vector<Matrix4>& phi_powers, std::size_t p, std::int64_t k,
                            const std::function<Vector4(std::int64_t)>& w) {
  const std::size_t d = phi_powers.size();
  QCAR_DEMAND(p <= d);
  Vector4 sum = Vector4::Zero();
  for (std::size_t i = 0; i < p; ++i) sum += phi_powers[d - 1 - i] * w(k + static_cast<std::int64_t>(i));
  return sum;
}

Matrix4 road_part_of_residual(const VehicleParams& vehicle, double step_s) {
  const QuarterCarModel model(vehicle);
  const ExactStep step(model, step_s);
  const Vector4 gamma = zero_order_hold(model.a(), model.b(), step_s).gamma;
  // W's columns (tyre stiffness, tyre damping) both lie along the wheel's
  // acceleration, so R_i's first column spans the road's response to s^i/i!.
  // Unit columns: the R_i scale as h^{i+1}, and l^T (Gamma's coordinate)
  // does not depend on the other columns' lengths.
  Matrix4 basis;
  basis.col(0) = gamma.normalized();
  for (Eigen::Index i = 0; i < 3; ++i)
    basis.col(i + 1) = step.road_response(static_cast<std::size_t>(i)).col(0).normalized();
  const Eigen::FullPivLU<Matrix4> lu(basis);
  QCAR_DEMAND(lu.isInvertible());
  // The first row of basis^{-1} gives Gamma.normalized()'s coordinate.
  const Eigen::Matrix<double, 1, 4> coordinate = lu.inverse().row(0) / gamma.norm();
  return Matrix4::Identity() - gamma * coordinate;
}

ExactPredictor::ExactPredictor(const Matrix4& phi, const Vector4& gamma, std::size_t delay_steps)
    : phi_(phi), gamma_(gamma), history_(delay_steps) {
  Matrix4 phi_power = Matrix4::Identity();
  for (std::size_t j = 1; j <= delay_steps; ++j) {
    kernel_.push_back(phi_power * gamma);  // Phi^{j-1} Gamma
    phi_power = phi_power * phi;
  }
  phi_to_d_ = phi_power;
  phi_to_d_gamma_ = phi_power * gamma;
}

void ExactPredictor::push(double u) {
  if (history_.capacity() == 0) return;  // d = 0: z stays zero
  z_ = phi_ * z_ + gamma_ * u - phi_to_d_gamma_ * history_.at(history_.capacity());
  history_.push(u);
}

Vector4 ExactPredictor::naive_sum() const {
  Vector4 sum = Vector4::Zero();
  for (std::size_t j = 1; j <= history_.capacity(); ++j) sum += kernel_[j - 1] * history_.at(j);
  return sum;
}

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
    case RoadTerm::kPreview: estimator.steps = d - std::min(d, s.controller.preview_ns / s.run.step_ns); break;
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
