// controller.road = "preview" (docs/road-aware-dbc.md): the DBC adds the
// road's effect over the horizon from the road the plant measures ahead.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "common/linear.hpp"
#include "controller/controller.hpp"
#include "controller/road_compensation.hpp"
#include "engine/in_process_transport.hpp"
#include "engine/lockstep.hpp"
#include "plant/quarter_car.hpp"
#include "test_support.hpp"

namespace qcar {
namespace {

using testing::body_displacement;
using testing::scenario_with;

std::string scientific(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3e", v);
  return text;
}

double largest_difference(const std::vector<double>& a, const std::vector<double>& b) {
  EXPECT_EQ(a.size(), b.size());
  double worst = 0;
  for (std::size_t k = 0; k < std::min(a.size(), b.size()); ++k) worst = std::max(worst, std::abs(a[k] - b[k]));
  return worst;
}

// The term against the discrete model itself: from X = 0, p steps driven by
// the road alone, then d - p steps of free motion, reach the term.
TEST(PreviewedRoadTerm, EqualsTheDiscreteModelDrivenByTheRoadAlone) {
  const Matrix4 phi = zero_order_hold(QuarterCarModel(scenario_with({}).vehicle).a(),
                                      QuarterCarModel(scenario_with({}).vehicle).b(), 0.001)
                          .phi;
  constexpr std::size_t d = 35;
  std::vector<Matrix4> powers;
  Matrix4 power = Matrix4::Identity();
  for (std::size_t i = 0; i < d; ++i, power = power * phi) powers.push_back(power);
  std::vector<Vector4> w;
  for (int j = 0; j < 200; ++j) w.push_back(Vector4::Random() * 1e-3);
  const auto road_effect = [&](std::int64_t j) { return w.at(static_cast<std::size_t>(j)); };
  for (std::size_t p : {std::size_t{0}, std::size_t{1}, std::size_t{17}, d}) {
    const std::int64_t k = 42;
    Vector4 x = Vector4::Zero();
    for (std::size_t i = 0; i < d; ++i) x = phi * x + (i < p ? w[k + i] : Vector4::Zero());
    const Vector4 term = previewed_road_term(powers, p, k, road_effect);
    EXPECT_LT((term - x).norm(), 1e-12 * std::max(1.0, x.norm())) << "p = " << p;
  }
}

struct PreviewCase {
  const char* name;
  std::vector<std::string> road;
};
void PrintTo(const PreviewCase& c, std::ostream* os) { *os << c.name; }

class FullPreview : public ::testing::TestWithParam<std::tuple<PreviewCase, const char*>> {};

// With P = D the prediction is exact, so the delayed loop is SFC without
// delay: the body displacement agrees at every row.
TEST_P(FullPreview, IsSfcWithoutDelay) {
  const auto& [road, integrator] = GetParam();
  std::vector<std::string> base = road.road;
  base.push_back(std::string("plant.integrator=") + integrator);
  auto sfc0 = base;
  sfc0.insert(sfc0.end(), {"controller.type=sfc", "actuator.delay=0", "controller.model_delay=0"});
  auto preview = base;
  preview.insert(preview.end(), {"controller.road=preview", "controller.preview=0.035"});
  const auto a = body_displacement(scenario_with(sfc0));
  const auto b = body_displacement(scenario_with(preview));
  const double worst = largest_difference(a, b);
  RecordProperty("largest_difference_m", scientific(worst));
  EXPECT_LT(worst, 1e-6);
  // It must be a test of something: the paper's DBC is far from it.
  EXPECT_GT(largest_difference(a, body_displacement(scenario_with(base))), 1e-4);
}

INSTANTIATE_TEST_SUITE_P(
    Roads, FullPreview,
    ::testing::Combine(::testing::Values(PreviewCase{"Bump", {}},
                                         PreviewCase{"Step", {"road.type=step", "road.height=0.05", "run.duration=3"}},
                                         PreviewCase{"IsoClassC", {"road.type=iso8608", "road.class=C", "run.duration=3"}}),
                       ::testing::Values("cvode", "exact")),
    [](const auto& test) { return std::string(std::get<0>(test.param).name) + "_" + std::get<1>(test.param); });

// The default horizon is the modelled delay.
TEST(RoadPreview, TheHorizonDefaultsToTheModelledDelay) {
  EXPECT_EQ(scenario_with({"controller.road=preview"}).controller.preview_ns, 35'000'000);
  EXPECT_EQ(scenario_with({"controller.road=preview", "controller.model_delay=0.02"}).controller.preview_ns,
            20'000'000);
  EXPECT_EQ(scenario_with({"controller.road=preview", "controller.preview=0.01"}).controller.preview_ns, 10'000'000);
}

// P = 0 previews nothing: the whole horizon is the estimate's.
TEST(RoadPreview, WithoutHorizonIsTheEstimate) {
  const std::vector<std::string> step = {"road.type=step", "road.height=0.05", "run.duration=1"};
  auto estimate = step;
  estimate.push_back("controller.road=estimate");
  auto preview0 = step;
  preview0.insert(preview0.end(), {"controller.road=preview", "controller.preview=0"});
  EXPECT_LT(largest_difference(body_displacement(scenario_with(estimate)), body_displacement(scenario_with(preview0))),
            1e-12);
}

// A shorter horizon sits between: the estimate past P costs a little.
TEST(RoadPreview, AShorterHorizonFallsBackToTheEstimatePastIt) {
  const std::vector<std::string> bump = {"plant.integrator=exact"};
  auto sfc0 = bump;
  sfc0.insert(sfc0.end(), {"controller.type=sfc", "actuator.delay=0", "controller.model_delay=0"});
  auto half = bump;
  half.insert(half.end(), {"controller.road=preview", "controller.preview=0.017"});
  auto estimate = bump;
  estimate.push_back("controller.road=estimate");
  const auto ideal = body_displacement(scenario_with(sfc0));
  const double half_error = largest_difference(ideal, body_displacement(scenario_with(half)));
  const double estimate_error = largest_difference(ideal, body_displacement(scenario_with(estimate)));
  RecordProperty("half_horizon_error_m", scientific(half_error));
  RecordProperty("estimate_error_m", scientific(estimate_error));
  EXPECT_GT(half_error, 1e-6);
  EXPECT_LT(half_error, estimate_error);
}

// The controller checks that the preview it needs has come.
TEST(RoadPreview, AMissingPreviewSampleIsAProtocolError) {
  auto dbc = make_controller(scenario_with({"controller.road=preview"}));
  ASSERT_EQ(dbc->preview_steps(), 35);
  for (std::int64_t j = 0; j < 35; ++j) dbc->preview({j, j * 1'000'000, 0.0, 0.0});  // 35 of 0..35
  SensorSample x;
  EXPECT_THROW(dbc->command(x), ProtocolError);
}

// On the wall clock a preview may be late, and the estimate covers what has
// not arrived. With P = D and no preview at all, it covers the whole
// horizon: the commands are the new estimate's (controller.road =
// "estimate"), not estimate_raw's, which took the actuator's error for road
// and tolerates no delay mismatch (issue #18).
TEST(RealTimePreview, WithNothingArrivedIsTheNewEstimateOverTheWholeHorizon) {
  const Scenario late = scenario_with({"run.pacing=realtime", "controller.road=preview", "controller.preview=0.035"});
  const Scenario estimate = scenario_with({"controller.road=estimate"});
  const Scenario raw = scenario_with({"controller.road=estimate_raw"});
  auto preview_late = make_controller(late);
  auto new_estimate = make_controller(estimate);
  auto raw_estimate = make_controller(raw);
  double worst_new = 0, worst_raw = 0;
  for (std::int64_t k = 0; k < 200; ++k) {
    SensorSample x;
    x.step = k;
    x.time_ns = k * late.run.step_ns;
    for (int i = 0; i < 4; ++i) x.state[i] = 0.01 * std::sin(0.05 * static_cast<double>(k) * (i + 1) + i);
    const double u = preview_late->command(x).force_N;
    worst_new = std::max(worst_new, std::abs(u - new_estimate->command(x).force_N));
    worst_raw = std::max(worst_raw, std::abs(u - raw_estimate->command(x).force_N));
  }
  EXPECT_EQ(preview_late->shortened_previews(), 200);
  EXPECT_LT(worst_new, 1e-9) << "raw differs by " << worst_raw;
  EXPECT_GT(worst_raw, 1e-3) << "the case does not tell the two estimates apart";
}


}  // namespace
}  // namespace qcar
