#include "plant/road.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "common/errors.hpp"

namespace qcar {
namespace {

constexpr double kPi = 3.14159265358979323846;

class FlatRoad final : public RoadProfile {
 public:
  FlatRoad(double speed, double start) : RoadProfile(speed, start) {}
  Point at_position(double) const override { return {0, 0}; }
};

// Half-cosine shape of height H over length L: the bump (full period) and
// the step (half period) differ only in what happens past L.
class CosineRoad final : public RoadProfile {
 public:
  CosineRoad(double speed, double start, double height, double length, bool is_step)
      : RoadProfile(speed, start), height_(height), length_(length), is_step_(is_step) {}
  Point at_position(double s) const override {
    if (s < 0) return {0, 0};
    if (s > length_) return {is_step_ ? height_ : 0, 0};
    const double k = (is_step_ ? kPi : 2 * kPi) / length_;
    return {height_ / 2 * (1 - std::cos(k * s)), height_ / 2 * k * std::sin(k * s)};
  }

 private:
  double height_, length_;
  bool is_step_;
};

class SineRoad final : public RoadProfile {
 public:
  SineRoad(double speed, double start, double amplitude, double wavelength)
      : RoadProfile(speed, start), amplitude_(amplitude), k_(2 * kPi / wavelength) {}
  Point at_position(double s) const override {
    if (s < 0) return {0, 0};
    return {amplitude_ * std::sin(k_ * s), amplitude_ * k_ * std::cos(k_ * s)};
  }

 private:
  double amplitude_, k_;
};

class Iso8608Road final : public RoadProfile {
 public:
  Iso8608Road(double speed, const RoadConfig& c) : RoadProfile(speed, c.start_m), fade_in_(c.fade_in_m) {
    constexpr double n0 = 0.1;
    const double gd0 = iso8608_reference_psd(c.iso_class);
    const auto count = static_cast<std::size_t>(c.components);
    const double dn = (c.n_max_cycles_per_m - c.n_min_cycles_per_m) / static_cast<double>(count);
    // mt19937_64 output is fixed by the standard; map it to [0, 1) by hand so
    // the phases do not depend on the library's distribution algorithms.
    std::mt19937_64 rng(c.seed);
    for (std::size_t i = 0; i < count; ++i) {
      const double n = c.n_min_cycles_per_m + (static_cast<double>(i) + 0.5) * dn;
      const double psd = gd0 * (n0 / n) * (n0 / n);
      const double unit = static_cast<double>(rng() >> 11) * 0x1.0p-53;
      components_.push_back({2 * kPi * n, std::sqrt(2 * psd * dn), 2 * kPi * unit});
    }
  }
  Point at_position(double s) const override {
    if (s < 0) return {0, 0};
    double h = 0, slope = 0;
    for (const auto& c : components_) {
      const double arg = c.wavenumber * s + c.phase;
      h += c.amplitude * std::cos(arg);
      slope -= c.amplitude * c.wavenumber * std::sin(arg);
    }
    if (fade_in_ > 0 && s < fade_in_) {
      const double w = 0.5 * (1 - std::cos(kPi * s / fade_in_));
      const double dw = 0.5 * kPi / fade_in_ * std::sin(kPi * s / fade_in_);
      return {w * h, w * slope + dw * h};
    }
    return {h, slope};
  }

 private:
  struct Component {
    double wavenumber;  // rad/m
    double amplitude;   // m
    double phase;       // rad
  };
  std::vector<Component> components_;
  double fade_in_;
};

class CsvRoad final : public RoadProfile {
 public:
  CsvRoad(double speed, const RoadConfig& c)
      : RoadProfile(speed, c.start_m), distance_(c.csv_distance_m), height_(c.csv_height_m) {
    QCAR_DEMAND(distance_.size() >= 2 && distance_.size() == height_.size());
  }
  Point at_position(double s) const override {
    if (s <= distance_.front()) return {height_.front(), 0};
    if (s >= distance_.back()) return {height_.back(), 0};
    const auto upper = std::upper_bound(distance_.begin(), distance_.end(), s);
    const std::size_t i = static_cast<std::size_t>(upper - distance_.begin()) - 1;
    const double slope = (height_[i + 1] - height_[i]) / (distance_[i + 1] - distance_[i]);
    return {height_[i] + slope * (s - distance_[i]), slope};
  }

 private:
  std::vector<double> distance_, height_;
};

}  // namespace

RoadSample RoadProfile::at(double t_s) const {
  const Point p = at_position(speed_ * t_s - start_);
  return {p.height_m, speed_ * p.slope};
}

double iso8608_reference_psd(char road_class) {
  QCAR_DEMAND(road_class >= 'A' && road_class <= 'H');
  // Class A is 16e-6 m^3; each class up is four times rougher.
  return 16e-6 * std::pow(4.0, road_class - 'A');
}

std::unique_ptr<RoadProfile> make_road(const RoadConfig& c, double speed) {
  switch (c.type) {
    case RoadType::kNone: return std::make_unique<FlatRoad>(speed, c.start_m);
    case RoadType::kBump: return std::make_unique<CosineRoad>(speed, c.start_m, c.height_m, c.length_m, false);
    case RoadType::kStep: return std::make_unique<CosineRoad>(speed, c.start_m, c.height_m, c.length_m, true);
    case RoadType::kSine: return std::make_unique<SineRoad>(speed, c.start_m, c.amplitude_m, c.wavelength_m);
    case RoadType::kIso8608: return std::make_unique<Iso8608Road>(speed, c);
    case RoadType::kCsv: return std::make_unique<CsvRoad>(speed, c);
  }
  QCAR_DEMAND(false);
  return nullptr;
}

}  // namespace qcar
