// Road profiles x0(t), evaluated at s = v t - road.start metres along the
// road. Heights are continuous; x0'(t) = v dx0/ds is exact wherever the
// profile has a derivative.
//   bump:    x0 = H/2 (1 - cos(2 pi s / L)),  0 <= s <= L, else 0
//   step:    x0 = H/2 (1 - cos(pi s / L)),    0 <= s <= L, H beyond
//   sine:    x0 = a sin(2 pi s / lambda),     s >= 0
//   iso8608: sum of N cosines with ISO 8608 class PSD Gd(n) = Gd(n0) (n/n0)^-2,
//            random phases from road.seed, half-cosine fade-in from s = 0
//   csv:     linear interpolation of (distance, height), ends held
//   none:    x0 = 0
#pragma once

#include <memory>

#include "common/scenario.hpp"
#include "plant/quarter_car.hpp"

namespace qcar {

class RoadProfile {
 public:
  virtual ~RoadProfile() = default;
  RoadSample at(double t_s) const;

  // Height and slope at road position s (m).
  struct Point {
    double height_m;
    double slope;  // dx0/ds
  };
  virtual Point at_position(double s_m) const = 0;

 protected:
  RoadProfile(double speed_m_per_s, double start_m) : speed_(speed_m_per_s), start_(start_m) {}

 private:
  double speed_;
  double start_;
};

std::unique_ptr<RoadProfile> make_road(const RoadConfig& config, double speed_m_per_s);

// ISO 8608 Gd(n0 = 0.1 cycles/m) of a class 'A'..'H', m^3.
double iso8608_reference_psd(char road_class);

}  // namespace qcar
