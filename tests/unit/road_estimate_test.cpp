// controller.road = "estimate" (docs/road-aware-dbc.md): the DBC adds to its
// prediction the one-step residual of its own model, held over the horizon.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "controller/controller.hpp"
#include "orchestrator/in_process_transport.hpp"
#include "orchestrator/lockstep.hpp"
#include "orchestrator/simulate.hpp"
#include "test_support.hpp"

namespace qcar {
namespace {

using testing::body_displacement;
using testing::scenario_with;

constexpr double kLinearModelTolerance_N = 1e-6;

RunSummary simulate(const Scenario& s, const std::string& name) {
  const std::string dir = ::testing::TempDir() + "qcar_road_estimate_" + name;
  std::filesystem::remove_all(dir);
  return simulate_in_process(s, dir);
}

TEST(RoadEstimate, LinearModelReproducesTheControlLaw) {
  auto dbc = make_controller(
      scenario_with({"controller.type=dbc", "controller.model_delay=0.012", "controller.road=estimate"}));
  const DiscreteLinearSystem sys = dbc->linear_model();
  ASSERT_EQ(sys.states(), 12 + 1 + 4);  // U_{k-1} .. U_{k-13}, X_{k-1}
  Eigen::VectorXd c = Eigen::VectorXd::Zero(sys.states());
  for (int k = 0; k < 60; ++k) {
    // From rest: the estimate starts with the second sample, as the model does from X_{-1} = 0.
    const Vector4 x = k == 0 ? Vector4::Zero() : Vector4(Vector4::Random() * 0.05);
    const double expected = (sys.h * c + sys.j * x)(0);
    c = sys.f * c + sys.g * x;
    SensorSample in;
    in.step = k;
    in.time_ns = k * 1'000'000;
    std::copy(x.data(), x.data() + 4, in.state.begin());
    EXPECT_NEAR(dbc->command(in).force_N, expected, kLinearModelTolerance_N) << "step " << k;
  }
}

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
}

}  // namespace
}  // namespace qcar
