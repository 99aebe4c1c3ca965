#include "controller/road_compensation.hpp"

#include <algorithm>
#include <map>
#include <string>

#include "common/errors.hpp"
#include "plant/exact_step.hpp"
#include "plant/quarter_car.hpp"

namespace qcar {
namespace {

// S_e Q, S_e = sum_{i<e} Phi^i: a disturbance w per step, held for the last
// e steps of the horizon, moves X_{k+d} by S_e w.
Matrix4 held_over(const Matrix4& phi, std::size_t e, const Matrix4& q) {
  Matrix4 power = Matrix4::Identity();
  Matrix4 horizon_sum = Matrix4::Zero();
  for (std::size_t i = 0; i < e; ++i, power = power * phi) horizon_sum += power;
  return horizon_sum * q;
}

// What the model misses over the last step, r_k = X_k - Phi X_{k-1} -
// Gamma u_{k-1} with u_{k-1} = U_{k-1-d} (the modelled delay). The new
// estimate takes a residual only from two samples measured one step apart:
// a held sample (a late one behind it) or a jump past lost ones would
// compare states that are not, so then it keeps the last residual.
// estimate_raw takes every pair, as it always did. Zero before the second
// sample.
class Residual {
 public:
  Residual(const DbcModel& m, bool raw) : phi_(m.phi), gamma_(m.gamma), delay_steps_(m.delay_steps), raw_(raw) {}

  // r_k; remembers X_k for the next one.
  Vector4 next(const Vector4& x, std::int64_t measured, std::int64_t k, const CommandHistory& history) {
    const bool one_step_apart = raw_ ? k > 0 : k > 0 && measured == previous_measured_ + 1;
    if (one_step_apart) residual_ = x - phi_ * previous_x_ - gamma_ * history.at(delay_steps_ + 1);
    previous_x_ = x;
    previous_measured_ = measured;
    return residual_;
  }

 private:
  Matrix4 phi_;
  Vector4 gamma_;
  std::size_t delay_steps_;
  bool raw_;
  Vector4 previous_x_ = Vector4::Zero();
  std::int64_t previous_measured_ = -1;  // the step previous_x_ was measured at
  Vector4 residual_ = Vector4::Zero();   // the last residual taken
};

class IgnoredRoad final : public RoadCompensation {
 public:
  void add_to(Vector4&, const Vector4&, std::int64_t, std::int64_t, const CommandHistory&) override {}
};

// estimate, estimate_raw: S Q r_k over the whole horizon.
class EstimatedRoad final : public RoadCompensation {
 public:
  EstimatedRoad(const DbcModel& m, std::size_t estimated_steps, bool raw, const Matrix4& q)
      : residual_(m, raw), horizon_sum_(held_over(m.phi, estimated_steps, q)) {}
  void add_to(Vector4& prediction, const Vector4& x, std::int64_t measured, std::int64_t k,
              const CommandHistory& history) override {
    const Vector4 term = horizon_sum_ * residual_.next(x, measured, k, history);
    prediction += term;
  }
  const Matrix4* loop_gain() const override { return &horizon_sum_; }

 private:
  Residual residual_;
  Matrix4 horizon_sum_;  // S Q
};

// preview: the previewed road over p = min(P, d) steps, the estimate over
// the e = d - p others (none when e = 0). On the wall clock a preview may
// be late: whatever has arrived, contiguous from k, for q <= p steps, and
// the estimate over the other d - q.
class PreviewedRoad final : public RoadCompensation {
 public:
  PreviewedRoad(const Scenario& s, const DbcModel& m, std::size_t estimated_steps, const Matrix4& q)
      : delay_steps_(m.delay_steps),
        preview_steps_(road_preview_steps(s)),
        previewed_(static_cast<std::size_t>(
            std::clamp<std::int64_t>(preview_steps_, 0, static_cast<std::int64_t>(delay_steps_)))),
        estimate_steps_(estimated_steps),
        realtime_(s.run.pacing == Pacing::kRealtime),
        residual_(m, false),
        horizon_sum_(held_over(m.phi, estimated_steps, q)),
        road_step_(QuarterCarModel(m.vehicle), m.step_s) {
    Matrix4 power = Matrix4::Identity();
    for (std::size_t i = 0; i < delay_steps_; ++i, power = power * m.phi) phi_powers_.push_back(power);
    if (realtime_) {  // the previewed part varies per step: S_e Q for every e = 0..d
      estimate_sums_.assign(1, Matrix4::Zero());
      Matrix4 sum = Matrix4::Zero();
      for (std::size_t e = 1; e <= delay_steps_; ++e) estimate_sums_.push_back((sum += phi_powers_[e - 1]) * q);
    }
  }

  void add_to(Vector4& prediction, const Vector4& x, std::int64_t measured, std::int64_t k,
              const CommandHistory& history) override {
    if (realtime_) {
      prediction += arrived_road(residual_.next(x, measured, k, history), k);
      return;
    }
    if (estimate_steps_ > 0) {
      const Vector4 term = horizon_sum_ * residual_.next(x, measured, k, history);
      prediction += term;
    }
    prediction += previewed_road(k);
  }

  void preview(const RoadPreviewSample& r, std::int64_t next_step) override {
    // Stale, or past the horizon: never needed (this also bounds the memory).
    if (r.step < next_step || r.step > next_step + preview_steps_) return;
    previews_[r.step] = RoadSample{r.road_height_m, r.road_vertical_speed};
  }
  std::int64_t preview_steps() const override { return preview_steps_; }
  std::int64_t shortened_previews() const override { return shortened_previews_; }
  const Matrix4* loop_gain() const override { return estimate_steps_ > 0 ? &horizon_sum_ : nullptr; }

 private:
  // sum_{i<p} Phi^{d-1-i} w_{k+i} from the road samples at steps k .. k + p.
  Vector4 previewed_road(std::int64_t k) {
    const auto road = [&](std::int64_t j) {
      const auto it = previews_.find(j);
      if (it == previews_.end())
        throw ProtocolError("the road preview for step " + std::to_string(j) + " had not arrived by step " +
                            std::to_string(k));
      return it->second;
    };
    const Vector4 term = previewed_road_term(phi_powers_, previewed_, k, [&](std::int64_t j) {
      return road_step_.road_effect(road(j), road(j + 1));
    });
    previews_.erase(previews_.begin(), previews_.lower_bound(k + 1));
    return term;
  }

  Vector4 arrived_road(const Vector4& r, std::int64_t k) {
    std::size_t q = 0;
    while (q < previewed_ && previews_.count(k + static_cast<std::int64_t>(q)) > 0 &&
           previews_.count(k + static_cast<std::int64_t>(q) + 1) > 0)
      ++q;
    if (q < previewed_) ++shortened_previews_;
    Vector4 term = estimate_sums_[delay_steps_ - q] * r;
    term += previewed_road_term(phi_powers_, q, k, [&](std::int64_t j) {
      return road_step_.road_effect(previews_.at(j), previews_.at(j + 1));
    });
    previews_.erase(previews_.begin(), previews_.lower_bound(k + 1));
    return term;
  }

  std::size_t delay_steps_;
  std::int64_t preview_steps_;  // P in steps
  std::size_t previewed_;       // p = min(P, d): the horizon's previewed steps
  std::size_t estimate_steps_;  // e = d - p, held at the estimate
  bool realtime_;
  Residual residual_;
  Matrix4 horizon_sum_;                 // S_e Q
  std::vector<Matrix4> estimate_sums_;  // realtime_: S_e Q, e = 0..d
  ExactStep road_step_;                 // w_j from two road samples
  std::vector<Matrix4> phi_powers_;     // Phi^0 .. Phi^{d-1}
  std::map<std::int64_t, RoadSample> previews_;  // by step, k .. k + P
  std::int64_t shortened_previews_ = 0;          // commands that had less than p steps of preview
};

}  // namespace

std::unique_ptr<RoadCompensation> make_road_compensation(const Scenario& s, const DbcModel& m,
                                                         std::size_t estimated_steps) {
  const RoadTerm road = s.controller.road;
  // Q, the road's part of the residual: I with estimate_raw. A real-time
  // preview falls back to the estimate for what has not arrived, even with
  // P >= D (it used I there, estimate_raw's, until the test
  // RealTimePreview.WithNothingArrivedIsTheNewEstimateOverTheWholeHorizon).
  const bool estimates = estimated_steps > 0 || (road == RoadTerm::kPreview && s.run.pacing == Pacing::kRealtime);
  const Matrix4 q = estimates && road != RoadTerm::kEstimateRaw ? road_part_of_residual(m.vehicle, m.step_s)
                                                                : Matrix4::Identity();
  if (road == RoadTerm::kPreview) return std::make_unique<PreviewedRoad>(s, m, estimated_steps, q);
  if (estimated_steps == 0) return std::make_unique<IgnoredRoad>();
  return std::make_unique<EstimatedRoad>(m, estimated_steps, road == RoadTerm::kEstimateRaw, q);
}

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

}  // namespace qcar
