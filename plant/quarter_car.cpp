#include "plant/quarter_car.hpp"

namespace qcar {

QuarterCarModel::QuarterCarModel(const VehicleParams& p) : params_(p) {
  const double m1 = p.m1_kg, m2 = p.m2_kg, k1 = p.k1_N_per_m, k2 = p.k2_N_per_m;
  const double b1 = p.b1_Ns_per_m, b2 = p.b2_Ns_per_m;
  a_ << 0, 0, 1, 0,
        0, 0, 0, 1,
        -(k1 + k2) / m1, k2 / m1, -(b1 + b2) / m1, b2 / m1,
        k2 / m2, -k2 / m2, b2 / m2, -b2 / m2;
  b_ << 0, 0, -1 / m1, 1 / m2;
  w_ << 0, 0,
        0, 0,
        k1 / m1, b1 / m1,
        0, 0;
}

double QuarterCarModel::body_acceleration(const Vector4& x, double force_N) const {
  const auto& p = params_;
  return (p.k2_N_per_m * (x(0) - x(1)) + p.b2_Ns_per_m * (x(2) - x(3)) + force_N) / p.m2_kg;
}

double QuarterCarModel::tire_load(const Vector4& x, const RoadSample& road) const {
  return params_.k1_N_per_m * (road.height_m - x(0)) + params_.b1_Ns_per_m * (road.vertical_speed - x(2));
}

}  // namespace qcar
