// controller.road = "estimate" (docs/road-aware-dbc.md): the DBC adds to its
// prediction the road's part of the one-step residual of its own model,
// held over the horizon; "estimate_raw" adds all of the residual.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "controller/controller.hpp"
#include "controller/road_compensation.hpp"
#include "plant/exact_step.hpp"
#include "plant/quarter_car.hpp"
#include "engine/in_process_transport.hpp"
#include "engine/lockstep.hpp"
#include "results/recorded_run.hpp"
#include "test_support.hpp"

namespace qcar {
namespace {

using testing::body_displacement;
using testing::scenario_with;

constexpr double kLinearModelTolerance_N = 1e-6;

RunSummary simulate(const Scenario& s, const std::string& name) {
  return simulate_in_process(s, testing::fresh_temp_dir("road_estimate_" + name));
}

// Q removes Gamma (the actuator's one-step input) and keeps the road's
// responses R_0..R_2 (a road force quadratic over the step) whole.
TEST(RoadEstimate, TheRoadPartOfTheResidualDropsGammaAndKeepsTheRoad) {
  const Scenario s = scenario_with({});
  const double h = to_seconds(s.run.step_ns);
  const QuarterCarModel model(s.vehicle);
  const Matrix4 q = road_part_of_residual(s.vehicle, h);
  const Vector4 gamma = zero_order_hold(model.a(), model.b(), h).gamma;
  EXPECT_LT((q * gamma).norm(), 1e-12 * gamma.norm());
  const ExactStep step(model, h);
  for (std::size_t i = 0; i < 3; ++i)
    for (Eigen::Index c = 0; c < 2; ++c) {
      const Vector4 road = step.road_response(i).col(c);
      EXPECT_LT((q * road - road).norm(), 1e-9 * road.norm()) << "R_" << i << " column " << c;
    }
  EXPECT_LT((q * q - q).norm(), 1e-9 * q.norm());  // a projection
  // A force error and a road force on the wheel together: Q finds the road.
  const Vector4 road = step.road_response(0).col(0) * 0.01;
  EXPECT_LT((q * (road + gamma * 250.0) - road).norm(), 1e-9 * road.norm());
}

class RoadEstimateForm : public ::testing::TestWithParam<const char*> {};

TEST_P(RoadEstimateForm, LinearModelReproducesTheControlLaw) {
  auto dbc = make_controller(scenario_with(
      {"controller.type=dbc", "controller.model_delay=0.012", std::string("controller.road=") + GetParam()}));
  const DiscreteLinearSystem sys = dbc->linear_model();
  ASSERT_EQ(sys.states(), 12 + 1 + 4);  // U_{k-1} .. U_{k-13}, X_{k-1}
  Eigen::VectorXd c = Eigen::VectorXd::Zero(sys.states());
  for (int k = 0; k < 60; ++k) {
    // From rest: the estimate starts with the second sample, as the model does from X_{-1} = 0.
    const Vector4 x = k == 0 ? Vector4::Zero() : Vector4(Vector4::Random() * 0.05);
    const double expected = (sys.h * c + sys.j * x)(0);
    c = sys.f * c + sys.g * x;
    SensorSample in;
    in.step = k;  // measured_step not given: measured at k
    in.time_ns = k * 1'000'000;
    std::copy(x.data(), x.data() + 4, in.state.begin());
    EXPECT_NEAR(dbc->command(in).force_N, expected, kLinearModelTolerance_N) << "step " << k;
  }
}

INSTANTIATE_TEST_SUITE_P(Both, RoadEstimateForm, ::testing::Values("estimate", "estimate_raw"));

// On a flat road the model misses nothing: the estimate stays zero and the
// loop is the paper's DBC.
TEST(RoadEstimate, OnAFlatRoadItIsThePapersDbc) {
  const std::vector<std::string> flat = {"road.type=none", "plant.integrator=exact",
                                         "plant.initial_state=[0.01, 0.03, 0.0, 0.0]"};
  auto with_estimate = flat;
  with_estimate.push_back("controller.road=estimate");
  const auto paper = body_displacement(scenario_with(flat));
  const auto estimated = body_displacement(scenario_with(with_estimate));
  ASSERT_EQ(paper.size(), estimated.size());
  double worst = 0;
  for (std::size_t k = 0; k < paper.size(); ++k) worst = std::max(worst, std::abs(paper[k] - estimated[k]));
  EXPECT_LT(worst, 1e-9);
}

// The flaw it fixes: on a 0.05 m step the paper's DBC settles far from the
// road; with the estimate it settles where SFC without delay does.
TEST(RoadEstimate, OnAStepRoadSettlesWhereSfcWithoutDelaySettles) {
  const std::vector<std::string> step = {"road.type=step", "road.height=0.05", "run.duration=6"};
  auto sfc0 = step;
  sfc0.insert(sfc0.end(), {"controller.type=sfc", "actuator.delay=0", "controller.model_delay=0"});
  auto paper = step;
  auto estimate = step;
  estimate.push_back("controller.road=estimate");
  const double settled_sfc0 = body_displacement(scenario_with(sfc0)).back();
  const double settled_paper = body_displacement(scenario_with(paper)).back();
  const double settled_estimate = body_displacement(scenario_with(estimate)).back();
  RecordProperty("settled_sfc0_m", std::to_string(settled_sfc0));
  RecordProperty("settled_paper_dbc_m", std::to_string(settled_paper));
  RecordProperty("settled_estimate_m", std::to_string(settled_estimate));
  EXPECT_GT(std::abs(settled_paper - settled_sfc0), 0.1) << "the paper's DBC no longer shows the bias";
  EXPECT_NEAR(settled_estimate, settled_sfc0, 1e-3);
  EXPECT_NEAR(settled_estimate, 0.034375, 1e-3);
}

// ... and so it does with the actual delay 5 ms off the modelled 35 ms: in
// steady state the residual is the road's alone, whatever the delay.
TEST(RoadEstimate, OnAStepRoadSettlesThereWithAWrongDelayToo) {
  for (const char* delay : {"actuator.delay=0.030", "actuator.delay=0.040"}) {
    const Scenario s = scenario_with({"road.type=step", "road.height=0.05", "run.duration=6",
                                      "controller.road=estimate", delay});
    const RunSummary r = simulate(s, std::string("step_") + (delay + 15));
    ASSERT_TRUE(r.complete) << delay;
    EXPECT_FALSE(r.outcome.diverged) << delay;
    const double settled = body_displacement(s).back();
    RecordProperty(std::string("settled_m_") + (delay + 15), std::to_string(settled));
    EXPECT_NEAR(settled, 0.034375, 1e-3) << delay;
  }
}

// On the paper's bump the estimate's RMS body acceleration is at least 25 %
// below the paper's DBC.
TEST(RoadEstimate, OnTheBumpCutsTheRmsBodyAccelerationByAQuarter) {
  const RunSummary paper = simulate(scenario_with({}), "paper");
  const RunSummary estimate = simulate(scenario_with({"controller.road=estimate"}), "estimate");
  ASSERT_TRUE(paper.complete && estimate.complete);
  RecordProperty("rms_body_acc_paper", std::to_string(paper.metrics.rms_body_acc));
  RecordProperty("rms_body_acc_estimate", std::to_string(estimate.metrics.rms_body_acc));
  RecordProperty("peak_susp_travel_paper", std::to_string(paper.metrics.peak_susp_travel));
  RecordProperty("peak_susp_travel_estimate", std::to_string(estimate.metrics.peak_susp_travel));
  RecordProperty("rms_tire_load_paper", std::to_string(paper.metrics.rms_tire_load));
  RecordProperty("rms_tire_load_estimate", std::to_string(estimate.metrics.rms_tire_load));
  EXPECT_LE(estimate.metrics.rms_body_acc, 0.75 * paper.metrics.rms_body_acc);
  EXPECT_LE(estimate.metrics.rms_body_acc, 0.51);
}

// The mismatch study (issue #18): the model fixed at 35 ms, the actual delay
// 30 or 40 ms. The estimate stays stable and below the paper's DBC; the raw
// form, which takes the force error for road, diverges.
TEST(RoadEstimate, OnTheBumpToleratesAWrongActuatorDelay) {
  const struct {
    const char* delay;
    double limit;
  } cases[] = {{"0.030", 0.45}, {"0.040", 0.60}};
  for (const auto& c : cases) {
    const std::string delay = std::string("actuator.delay=") + c.delay;
    const RunSummary estimate =
        simulate(scenario_with({"controller.road=estimate", delay}), std::string("bump_") + c.delay);
    ASSERT_TRUE(estimate.complete) << delay;
    RecordProperty(std::string("rms_body_acc_estimate_") + c.delay, std::to_string(estimate.metrics.rms_body_acc));
    EXPECT_FALSE(estimate.outcome.diverged) << delay;
    EXPECT_TRUE(estimate.stability.stable) << delay;
    EXPECT_LE(estimate.metrics.rms_body_acc, c.limit) << delay;
    const RunSummary raw =
        simulate(scenario_with({"controller.road=estimate_raw", delay}), std::string("bump_raw_") + c.delay);
    ASSERT_TRUE(raw.complete) << delay;
    EXPECT_TRUE(raw.outcome.diverged) << delay;
    EXPECT_FALSE(raw.stability.stable) << delay;
  }
}

// Actuator dynamics the model leaves out (a first-order lag; the transport
// delay as a 20-cell upwind PDE, whose numerical diffusion smears it) make
// the applied force differ from U_{k-d} too, still along Gamma, so the
// estimate stays stable and below the paper's DBC. The raw form does not.
TEST(RoadEstimate, OnTheBumpToleratesActuatorDynamicsTheModelLeavesOut) {
  for (const char* dynamics : {"actuator.lag=0.005", "actuator.cells=20"}) {
    const RunSummary paper = simulate(scenario_with({dynamics}), std::string("dyn_paper_") + (dynamics + 9));
    const RunSummary estimate =
        simulate(scenario_with({dynamics, "controller.road=estimate"}), std::string("dyn_") + (dynamics + 9));
    const RunSummary raw =
        simulate(scenario_with({dynamics, "controller.road=estimate_raw"}), std::string("dyn_raw_") + (dynamics + 9));
    ASSERT_TRUE(paper.complete && estimate.complete && raw.complete) << dynamics;
    RecordProperty(std::string("rms_body_acc_estimate_") + (dynamics + 9), std::to_string(estimate.metrics.rms_body_acc));
    EXPECT_TRUE(estimate.stability.stable) << dynamics;
    EXPECT_LT(estimate.metrics.rms_body_acc, 0.75 * paper.metrics.rms_body_acc) << dynamics;
    EXPECT_FALSE(raw.stability.stable) << dynamics;
  }
}

// A 2 ms sensor link the model leaves out delays every sample: the residual
// then compares a state with the force of another step, an error along
// Gamma that the estimate drops. The raw form diverges within 1.4 s.
TEST(RoadEstimate, OnTheBumpToleratesADelayedSensorLink) {
  const RunSummary estimate =
      simulate(scenario_with({"controller.road=estimate", "network.sensor.delay=0.002"}), "sensor_link");
  ASSERT_TRUE(estimate.complete);
  RecordProperty("rms_body_acc_estimate_sensor_2ms", std::to_string(estimate.metrics.rms_body_acc));
  EXPECT_FALSE(estimate.outcome.diverged);
  EXPECT_TRUE(estimate.stability.stable);
  EXPECT_LE(estimate.metrics.rms_body_acc, 0.6);
  const RunSummary raw =
      simulate(scenario_with({"controller.road=estimate_raw", "network.sensor.delay=0.002"}), "sensor_link_raw");
  ASSERT_TRUE(raw.complete);
  EXPECT_TRUE(raw.outcome.diverged);
}

// A jittered sensor link holds a sample while a late one is behind it, then
// jumps: two such samples are not one step apart, and their residual is no
// road. The estimate keeps its last residual over them and beats the
// paper's DBC (0.63 against 0.87 m/s²); taking every pair (1.03) did not.
TEST(RoadEstimate, OverAJitteredSensorLinkItPairsOnlySamplesMeasuredOneStepApart) {
  const std::vector<std::string> link = {"network.sensor.delay=0.002", "network.sensor.jitter=exponential",
                                         "network.sensor.jitter_mean=0.002"};
  auto estimate = link;
  estimate.push_back("controller.road=estimate");
  const RunSummary paper = simulate(scenario_with(link), "jitter_paper");
  const RunSummary estimated = simulate(scenario_with(estimate), "jitter_estimate");
  ASSERT_TRUE(paper.complete && estimated.complete);
  RecordProperty("rms_body_acc_paper", std::to_string(paper.metrics.rms_body_acc));
  RecordProperty("rms_body_acc_estimate", std::to_string(estimated.metrics.rms_body_acc));
  EXPECT_FALSE(estimated.outcome.diverged);
  EXPECT_LT(estimated.metrics.rms_body_acc, 0.8 * paper.metrics.rms_body_acc);
}

// At the modelled delay the two forms agree: a residual that is all road
// has (to a road quadratic over each step) no part along Gamma.
TEST(RoadEstimate, AtTheModelledDelayBothFormsAgree) {
  const auto separated = body_displacement(scenario_with({"controller.road=estimate"}));
  const auto raw = body_displacement(scenario_with({"controller.road=estimate_raw"}));
  ASSERT_EQ(separated.size(), raw.size());
  double worst = 0;
  for (std::size_t k = 0; k < raw.size(); ++k) worst = std::max(worst, std::abs(separated[k] - raw[k]));
  RecordProperty("largest_body_disp_difference_m", std::to_string(worst));
  EXPECT_LT(worst, 1e-9);
}

}  // namespace
}  // namespace qcar
