#include "plant/plant.hpp"

#include "common/errors.hpp"

namespace qcar {
namespace {

class PlantRightHandSide final : public OdeRightHandSide {
 public:
  PlantRightHandSide(const QuarterCarModel& model, const RoadProfile& road, double force_N)
      : model_(model), road_(road), force_N_(force_N) {}
  void derivatives(double t, const double* x, double* dxdt) const override {
    Eigen::Map<Vector4> out(dxdt);
    out = model_.derivatives(Eigen::Map<const Vector4>(x), force_N_, road_.at(t));
  }

 private:
  const QuarterCarModel& model_;
  const RoadProfile& road_;
  double force_N_;
};

CvodeSettings plant_settings(const PlantConfig& p) { return {p.rtol, p.atol, static_cast<long>(p.max_internal_steps)}; }

}  // namespace

QuarterCarPlant::QuarterCarPlant(const Scenario& s)
    : model_(s.vehicle),
      road_(make_road(s.road, s.vehicle.speed_m_per_s)),
      step_ns_(s.run.step_ns),
      x_(Eigen::Map<const Vector4>(s.plant.initial_state.data())),
      road_at_step_(road_->at(to_seconds(time_of(step_)))) {
  if (s.plant.integrator == PlantIntegrator::kCvode) {
    integrator_ = std::make_unique<CvodeIntegrator>(model_.a(), plant_settings(s.plant));
    return;
  }
  // d/ds [X; v0; v1; v2; v3] = [[A, I, 0, 0, 0], [0, 0, I, 0, 0], [0, 0, 0, I, 0], [0, 0, 0, 0, I], 0]:
  // v0(s) = sum_i v_i(0) s^i/i! forces X, and block (0, i+1) of the
  // exponential is int_0^h e^{A(h-s)} s^i/i! ds.
  constexpr int n = 4, blocks = 5;
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(n * blocks, n * blocks);
  m.topLeftCorner(n, n) = model_.a();
  for (int b = 0; b + 1 < blocks; ++b) m.block(n * b, n * (b + 1), n, n) = Matrix4::Identity();
  const double h = to_seconds(step_ns_);
  const Eigen::MatrixXd e = matrix_exponential(m * h);
  exact_.phi = e.topLeftCorner(n, n);
  exact_.gamma_u = e.block(0, n, n, n) * model_.b();  // int_0^h e^{A(h-s)} ds B
  for (int i = 0; i < 4; ++i) exact_.road_response[static_cast<std::size_t>(i)] = e.block(0, n * (i + 1), n, n) * model_.w();
}

SensorSample QuarterCarPlant::sample(std::int64_t step) const {
  QCAR_DEMAND(step == step_);
  SensorSample out;
  out.step = step;
  out.time_ns = time_of(step);
  Eigen::Map<Vector4>(out.state.data()) = x_;
  out.road_height_m = road_at_step_.height_m;
  out.road_vertical_speed = road_at_step_.vertical_speed;
  return out;
}

void QuarterCarPlant::advance(const ForceSample& applied) {
  const std::int64_t step = applied.step;
  QCAR_DEMAND(step == step_);
  const RoadSample next_road = road_->at(to_seconds(time_of(step + 1)));
  if (integrator_) {
    const PlantRightHandSide rhs(model_, *road_, applied.force_N);
    integrator_->integrate(rhs, to_seconds(time_of(step)), to_seconds(time_of(step + 1)), x_.data());
  } else {
    advance_exact(applied.force_N, next_road);
  }
  road_at_step_ = next_road;
  ++step_;
}

void QuarterCarPlant::advance_exact(double force_N, const RoadSample& r1) {
  const double h = to_seconds(step_ns_);
  const RoadSample& r0 = road_at_step_;
  // x0(s) = a0 + a1 s + a2 s^2 + a3 s^3 through (x0, x0') at both ends; the
  // forcing W [x0; x0'] is then sum_i s^i/i! W [i! a_i; (i+1)! a_{i+1}].
  const double dy = (r1.height_m - r0.height_m) / h;
  const double a[5] = {r0.height_m, r0.vertical_speed, (3 * dy - 2 * r0.vertical_speed - r1.vertical_speed) / h,
                       (-2 * dy + r0.vertical_speed + r1.vertical_speed) / (h * h), 0.0};
  constexpr double factorial[5] = {1, 1, 2, 6, 24};
  Vector4 next = exact_.phi * x_ + exact_.gamma_u * force_N;
  for (std::size_t i = 0; i < 4; ++i)
    next += exact_.road_response[i] * Eigen::Vector2d(factorial[i] * a[i], factorial[i + 1] * a[i + 1]);
  x_ = next;
}
}  // namespace qcar
