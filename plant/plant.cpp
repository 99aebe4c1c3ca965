#include "plant/plant.hpp"

#include "common/errors.hpp"

namespace qcar {
namespace {

// The road's response from rest: dXr/dt = A Xr + W [x0(t); x0'(t)].
class RoadRightHandSide final : public OdeRightHandSide {
 public:
  RoadRightHandSide(const QuarterCarModel& model, const RoadProfile& road) : model_(model), road_(road) {}
  void derivatives(double t, const double* x, double* dxdt) const override {
    Eigen::Map<Vector4> out(dxdt);
    out = model_.derivatives(Eigen::Map<const Vector4>(x), 0.0, road_.at(t));
  }

 private:
  const QuarterCarModel& model_;
  const RoadProfile& road_;
};

CvodeSettings plant_settings(const PlantConfig& p) { return {p.rtol, p.atol, static_cast<long>(p.max_internal_steps)}; }

}  // namespace

QuarterCarPlant::QuarterCarPlant(const Scenario& s)
    : model_(s.vehicle),
      road_(make_road(s.road, s.vehicle.speed_m_per_s)),
      step_ns_(s.run.step_ns),
      x_(Eigen::Map<const Vector4>(s.plant.initial_state.data())),
      exact_(model_, to_seconds(step_ns_)),
      road_at_step_(road_->at(to_seconds(time_of(step_)))) {
  if (s.plant.integrator == PlantIntegrator::kCvode) {
    held_response_ = x_;
    road_rhs_ = std::make_unique<RoadRightHandSide>(model_, *road_);
    integrator_ = std::make_unique<CvodeIntegrator>(model_.a(), plant_settings(s.plant));
    // At most one lockstep step per internal step: CVODE sees the road at
    // least as finely as the restarted integrator it replaced did.
    integrator_->start(*road_rhs_, to_seconds(time_of(step_)), road_response_.data(), to_seconds(step_ns_));
  }
}

SensorSample QuarterCarPlant::sample(std::int64_t step) const {
  QCAR_DEMAND(step == step_);
  SensorSample out;
  out.step = step;
  out.measured_step = step;
  out.time_ns = time_of(step);
  Eigen::Map<Vector4>(out.state.data()) = x_;
  out.road_height_m = road_at_step_.height_m;
  out.road_vertical_speed = road_at_step_.vertical_speed;
  return out;
}

RoadPreviewSample QuarterCarPlant::road_ahead(std::int64_t step) const {
  const RoadSample road = road_->at(to_seconds(time_of(step)));
  return {step, time_of(step), road.height_m, road.vertical_speed};
}

std::vector<RoadPreviewSample> QuarterCarPlant::road_preview_through(std::int64_t last_step) {
  std::vector<RoadPreviewSample> out;
  for (; previewed_through_ < last_step; ++previewed_through_) out.push_back(road_ahead(previewed_through_ + 1));
  return out;
}

void QuarterCarPlant::advance(const ForceSample& applied) {
  const std::int64_t step = applied.step;
  QCAR_DEMAND(step == step_);
  const RoadSample next_road = road_->at(to_seconds(time_of(step + 1)));
  if (integrator_) {
    held_response_ = exact_.held(held_response_, applied.force_N);
    integrator_->advance_to(to_seconds(time_of(step + 1)), road_response_.data());
    x_ = held_response_ + road_response_;
  } else {
    x_ = exact_.next(x_, applied.force_N, road_at_step_, next_road);
  }
  road_at_step_ = next_road;
  ++step_;
}

}  // namespace qcar
