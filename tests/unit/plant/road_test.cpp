#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "plant/road.hpp"
#include "test_support.hpp"

namespace qcar {
namespace {

using testing::scenario_with;

constexpr double kSlopeTolerance = 1e-6;  // central difference with dt = 1e-6 s

// x0'(t) is the exact derivative: compare with a central difference away from kinks.
void expect_derivative_is_exact(const Scenario& s, double t_end) {
  const auto road = make_road(s.road, s.vehicle.speed_m_per_s);
  constexpr double dt = 1e-6;
  for (double t = 0.0013; t < t_end; t += 0.0137) {
    const double numeric = (road->at(t + dt).height_m - road->at(t - dt).height_m) / (2 * dt);
    EXPECT_NEAR(road->at(t).vertical_speed, numeric, kSlopeTolerance * std::max(1.0, std::abs(numeric)))
        << "t = " << t;
  }
}

TEST(Road, BumpFollowsReferenceDefinition) {
  const Scenario s = scenario_with({});  // H = 0.05, L = 5, start = 5, v = 20
  const auto road = make_road(s.road, s.vehicle.speed_m_per_s);
  EXPECT_EQ(road->at(0.0).height_m, 0.0);
  EXPECT_EQ(road->at(0.2).height_m, 0.0);                     // s = -1
  EXPECT_NEAR(road->at(0.375).height_m, 0.05, 1e-15);         // s = L/2, the crest
  EXPECT_NEAR(road->at(0.3125).height_m, 0.025, 1e-15);       // s = L/4
  EXPECT_EQ(road->at(1.0).height_m, 0.0);                     // past the bump
  expect_derivative_is_exact(s, 1.0);
}

TEST(Road, StepRampsToHeightAndStays) {
  const Scenario s = scenario_with({"road.type=step", "road.height=0.1", "road.length=2", "road.start=0"});
  const auto road = make_road(s.road, s.vehicle.speed_m_per_s);
  EXPECT_NEAR(road->at(0.05).height_m, 0.05, 1e-15);  // s = 1 = L/2
  EXPECT_EQ(road->at(0.5).height_m, 0.1);
  EXPECT_EQ(road->at(0.5).vertical_speed, 0.0);
  expect_derivative_is_exact(s, 0.2);
}

TEST(Road, SineHasAmplitudeAndWavelength) {
  const Scenario s = scenario_with({"road.type=sine", "road.amplitude=0.02", "road.wavelength=8", "road.start=0"});
  const auto road = make_road(s.road, s.vehicle.speed_m_per_s);
  EXPECT_NEAR(road->at(0.1).height_m, 0.02, 1e-15);  // s = 2 = lambda/4
  EXPECT_NEAR(road->at(0.4).height_m, 0.0, 1e-15);   // s = 8
  expect_derivative_is_exact(s, 1.0);
}

TEST(Road, Iso8608IsDeterministicPerSeedWithClassVariance) {
  const Scenario a = scenario_with({"road.type=iso8608", "road.class=C", "road.start=0", "road.fade_in=0"});
  const Scenario b = scenario_with({"road.type=iso8608", "road.class=C", "road.start=0", "road.fade_in=0"});
  const Scenario other = scenario_with({"road.type=iso8608", "road.start=0", "run.seed=2"});
  const auto ra = make_road(a.road, 20), rb = make_road(b.road, 20), ro = make_road(other.road, 20);
  EXPECT_EQ(ra->at(1.234).height_m, rb->at(1.234).height_m);
  EXPECT_NE(ra->at(1.234).height_m, ro->at(1.234).height_m);
  // Variance over a long road equals int Gd(n) dn = Gd(n0) n0^2 (1/n_min - 1/n_max)
  // within the sampling error of a finite road.
  double sum_sq = 0;
  int count = 0;
  for (double s_m = 0; s_m < 20000; s_m += 0.25, ++count) sum_sq += std::pow(ra->at_position(s_m).height_m, 2);
  const double expected = 256e-6 * 0.01 * (1 / 0.011 - 1 / 2.83);
  EXPECT_NEAR(sum_sq / count, expected, 0.1 * expected);
  expect_derivative_is_exact(a, 2.0);
}

TEST(Road, CsvIsLinearlyInterpolatedWithEndsHeld) {
  const std::string path = ::testing::TempDir() + "/road.csv";
  std::ofstream(path) << "distance,height\n0,0\n10,0.1\n20,0.1\n30,0\n";
  const Scenario s = scenario_with({"road.type=csv", "road.file=" + path, "road.start=0"});
  const auto road = make_road(s.road, s.vehicle.speed_m_per_s);
  EXPECT_NEAR(road->at(0.25).height_m, 0.05, 1e-15);     // s = 5
  EXPECT_NEAR(road->at(0.25).vertical_speed, 0.2, 1e-15);  // v * 0.01
  EXPECT_NEAR(road->at(1.25).height_m, 0.05, 1e-15);     // s = 25
  EXPECT_EQ(road->at(10.0).height_m, 0.0);
  EXPECT_EQ(road->at(10.0).vertical_speed, 0.0);
}

}  // namespace
}  // namespace qcar
