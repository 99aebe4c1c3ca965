#include <gtest/gtest.h>

#include "engine/in_process_transport.hpp"
#include "engine/lockstep.hpp"
#include "analysis/stability.hpp"
#include "test_support.hpp"

namespace qcar {
namespace {

using testing::scenario_with;

constexpr double kLiftedAgreement_m = 1e-8;  // lifted linear loop vs CVODE components
const char* const kInitialState = "plant.initial_state=[0.01, 0.03, 0.0, 0.0]";

// Peak |x2| over the last second of a road-free run, relative to the start.
double late_body_amplitude(const Scenario& s) {
  InProcessTransport transport(s);
  double late = 0;
  const auto outcome = run_lockstep(s, transport, [&](const StepRecord& r) {
    if (r.sensor().time_ns >= s.run.duration_ns - kNanosPerSecond) late = std::max(late, std::abs(r.sensor().state[1]));
  });
  if (outcome.diverged) return INFINITY;
  return late / 0.03;
}

TEST(Stability, SfcIsStableWithoutDelay) {
  const Scenario s = scenario_with(
      {"controller.type=sfc", "actuator.delay=0", "road.type=none", "run.duration=10", kInitialState});
  EXPECT_TRUE(analyse_stability(s).stable);
  EXPECT_LT(late_body_amplitude(s), 1e-3);
}

TEST(Stability, SfcIsUnstableWith35msDelay) {
  const Scenario s = scenario_with({"controller.type=sfc", "actuator.delay=0.035", "road.type=none",
                                    "run.duration=20", kInitialState});
  const auto report = analyse_stability(s);
  EXPECT_FALSE(report.stable);
  EXPECT_GT(report.spectral_radius, 1.0);
  EXPECT_GT(late_body_amplitude(s), 10.0) << "the response must grow";
}

TEST(Stability, DbcIsStableWith35msDelay) {
  for (const char* form : {"controller.predictor=exact", "controller.predictor=ode"}) {
    const Scenario s = scenario_with({"controller.type=dbc", "actuator.delay=0.035", "controller.model_delay=0.035",
                                      "road.type=none", "run.duration=10", kInitialState, form});
    EXPECT_TRUE(analyse_stability(s).stable);
    EXPECT_LT(late_body_amplitude(s), 1e-3) << form;
  }
}

TEST(Stability, LiftedLoopReproducesTheSimulatedComponents) {
  // Mismatched delays, an upwind grid and a lag: every block of the lifted
  // matrix is exercised, against the CVODE plant and the real components.
  const Scenario s = scenario_with({"controller.type=dbc", "actuator.delay=0.02", "controller.model_delay=0.025",
                                    "actuator.cells=30", "actuator.courant=0.8", "actuator.lag=0.004",
                                    "network.sensor.delay=0.003", "network.command.delay=0.004",
                                    "road.type=none", "run.duration=1", kInitialState});
  const Eigen::MatrixXd m = lifted_closed_loop(s);
  Eigen::VectorXd xi = Eigen::VectorXd::Zero(m.rows());
  xi.head<4>() = Eigen::Vector4d(0.01, 0.03, 0.0, 0.0);
  InProcessTransport transport(s);
  double worst = 0;
  run_lockstep(s, transport, [&](const StepRecord& r) {
    worst = std::max(
        worst,
        (Eigen::Map<const Eigen::Vector4d>(r.sensor().state.data()) - xi.head<4>()).head<2>().cwiseAbs().maxCoeff());
    xi = m * xi;
  });
  EXPECT_LT(worst, kLiftedAgreement_m);
}

TEST(Stability, DiscreteSfcMarginMatchesContinuousDelayMargin) {
  // The sampled loop adds about h/2 of delay through the hold; the whole-step
  // margin must sit within two steps of the continuous one.
  const Scenario s = scenario_with({"controller.type=sfc"});
  const auto continuous = continuous_sfc_delay_margin(s);
  ASSERT_TRUE(continuous.stable_without_delay);
  ASSERT_TRUE(continuous.has_crossover);
  const auto discrete = discrete_delay_margin(s, 60);
  ASSERT_FALSE(discrete.stable_intervals.empty());
  EXPECT_EQ(discrete.stable_intervals.front().first_steps, 0);
  const double discrete_s = static_cast<double>(discrete.stable_intervals.front().last_steps) * 1e-3;
  EXPECT_NEAR(discrete_s, continuous.delay_margin_s, 2e-3);
  EXPECT_LT(continuous.delay_margin_s, 0.035) << "35 ms must exceed the SFC delay margin";
}

TEST(Stability, ExtraCommandLinkDelayToleratedMatchesTheActuatorScan) {
  // With a pure-shift actuator, command-link delay and actuator delay are the same thing.
  for (const char* controller : {"controller.type=sfc", "controller.type=dbc"}) {
    const Scenario s = scenario_with({controller, "actuator.delay=0.01"});
    const auto scan = discrete_delay_margin(s, 120);
    ASSERT_TRUE(scan.around_scenario.has_value()) << controller;
    EXPECT_EQ(extra_link_delay_tolerated(s, "command", 120), scan.around_scenario->last_steps - 10) << controller;
  }
}

TEST(Stability, CompensatingTheNetworkDelayRestoresThePrediction) {
  // DBC modelling only the actuator delay, facing 60 ms more on the network,
  // is unstable; modelling actuator + network delay makes it stable again.
  const std::vector<std::string> network = {"controller.type=dbc", "network.command.delay=0.06"};
  auto fixed = network, compensated = network;
  compensated.push_back("controller.compensate=network");
  EXPECT_FALSE(analyse_stability(scenario_with(fixed)).stable);
  const Scenario s = scenario_with(compensated);
  EXPECT_EQ(s.controller.model_delay_ns, 95'000'000);
  EXPECT_TRUE(analyse_stability(s).stable);
}

// The road estimate (issue #18) drops the residual's part along Gamma, where
// a wrong delay or a late sample shows, so the loop keeps the paper's DBC's
// tolerance: 0..89 steps of actuator delay, 54 extra steps on either link.
// So does the preview with P < D, which estimates the rest of the horizon.
// The raw form (the whole residual) holds at the modelled delay only.
struct Tolerance {
  std::int64_t first = -1, last = -1, sensor = -1, command = -1;
};

Tolerance tolerance(const Scenario& s) {
  constexpr std::int64_t kScan = 95;  // the paper's DBC fails from 90 steps
  Tolerance t;
  const auto scan = discrete_delay_margin(s, kScan);
  if (scan.around_scenario) {
    t.first = scan.around_scenario->first_steps;
    t.last = scan.around_scenario->last_steps;
  }
  t.sensor = extra_link_delay_tolerated(s, "sensor", 60);
  t.command = extra_link_delay_tolerated(s, "command", 60);
  return t;
}

TEST(Stability, TheRoadEstimateToleratesTheDelaysThePapersDbcDoes) {
  const Tolerance paper = tolerance(scenario_with({"controller.type=dbc", "controller.road=ignore"}));
  EXPECT_EQ(paper.first, 0);
  EXPECT_EQ(paper.last, 89);
  EXPECT_EQ(paper.sensor, 54);
  EXPECT_EQ(paper.command, 54);
  for (const std::vector<std::string>& road :
       {std::vector<std::string>{"controller.road=estimate"},
        std::vector<std::string>{"controller.road=preview", "controller.preview=0.017"}}) {
    auto overrides = road;
    overrides.push_back("controller.type=dbc");
    const Tolerance t = tolerance(scenario_with(overrides));
    EXPECT_EQ(t.first, paper.first) << road.back();
    EXPECT_EQ(t.last, paper.last) << road.back();
    EXPECT_EQ(t.sensor, paper.sensor) << road.back();
    EXPECT_EQ(t.command, paper.command) << road.back();
  }
  const Tolerance raw = tolerance(scenario_with({"controller.type=dbc", "controller.road=estimate_raw"}));
  EXPECT_EQ(raw.first, 35);
  EXPECT_EQ(raw.last, 35);
  EXPECT_EQ(raw.sensor, 0);
  EXPECT_EQ(raw.command, 0);
}

TEST(Stability, DbcToleratesItsModelledDelay) {
  const Scenario s = scenario_with({"controller.type=dbc"});
  const auto report = discrete_delay_margin(s, 80);
  ASSERT_TRUE(report.around_scenario.has_value());
  EXPECT_LE(report.around_scenario->first_steps, 35);
  EXPECT_GE(report.around_scenario->last_steps, 35);
}

}  // namespace
}  // namespace qcar

namespace qcar {
namespace {

constexpr double kSparseAgreement = 1e-7;  // Arnoldi vs dense QR; dense itself errs by ~1e-8 on long shifts

double dense_radius(const Scenario& s) {
  return Eigen::EigenSolver<Eigen::MatrixXd>(Eigen::MatrixXd(lifted_closed_loop(s)), false)
      .eigenvalues()
      .cwiseAbs()
      .maxCoeff();
}

// Above a few hundred states the analysis is sparse (issue #12 C10): it must
// give the dense answer, stable and unstable, on every kind of block.
TEST(Stability, SparseAnalysisAgreesWithTheDenseEigenvalues) {
  for (const std::vector<std::string>& sets :
       {std::vector<std::string>{"controller.type=sfc", "actuator.delay=0.2"},
        std::vector<std::string>{"controller.type=sfc", "actuator.delay=0.4"},
        std::vector<std::string>{"controller.type=dbc", "actuator.delay=0.3", "controller.model_delay=0.25"},
        std::vector<std::string>{"controller.type=dbc", "actuator.delay=0.2", "controller.model_delay=0.2",
                                 "network.sensor.delay=0.05", "network.sensor.max_delay=0.05",
                                 "network.command.delay=0.04", "network.command.max_delay=0.04"},
        std::vector<std::string>{"controller.type=dbc", "actuator.delay=0.15", "controller.model_delay=0.15",
                                 "actuator.cells=200", "actuator.courant=0.9", "actuator.lag=0.004"}}) {
    const Scenario s = testing::scenario_with(sets);
    const StabilityReport r = analyse_stability(s);
    ASSERT_TRUE(r.analysed) << r.note;
    ASSERT_GT(r.lifted_states, 150) << "the sparse path must be the one tested";
    const double dense = dense_radius(s);
    EXPECT_NEAR(r.spectral_radius, dense, kSparseAgreement) << sets.back();
    EXPECT_EQ(r.stable, dense < 1.0) << sets.back();
  }
}

// A 5 s delay modelled exactly: the lifted loop has 10004 states, far past
// what dense eigenvalues allow (it used 5.3 GB at 10 s); the exact predictor
// makes it the delay-free SFC loop, so their spectral radii agree.
TEST(Stability, ALongDelayIsAnalysedSparselyAndEqualsTheDelayFreeLoop) {
  const StabilityReport r = analyse_stability(
      testing::scenario_with({"controller.type=dbc", "actuator.delay=5", "controller.model_delay=5"}));
  ASSERT_TRUE(r.analysed) << r.note;
  EXPECT_EQ(r.lifted_states, 10004);
  const StabilityReport free = analyse_stability(testing::scenario_with({"controller.type=sfc", "actuator.delay=0"}));
  EXPECT_NEAR(r.spectral_radius, free.spectral_radius, 1e-9);
  EXPECT_TRUE(r.stable);
}

TEST(Stability, BeyondWhatCanBeAnalysedIsSkippedWithANote) {
  const Scenario s = testing::scenario_with(
      {"run.step=1e-5", "actuator.delay=10", "controller.model_delay=10", "run.duration=0.001"});
  const StabilityReport r = analyse_stability(s);
  EXPECT_FALSE(r.analysed);
  EXPECT_GT(r.lifted_states, kMaxLiftedStates);
  EXPECT_NE(r.note.find("not analysed"), std::string::npos) << r.note;
}

}  // namespace
}  // namespace qcar
