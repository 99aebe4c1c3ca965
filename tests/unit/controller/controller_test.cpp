#include "controller/controller.hpp"

#include <gtest/gtest.h>

#include "common/linear.hpp"
#include "controller/controller_component.hpp"
#include "controller/delay_predictor.hpp"
#include "engine/in_process_transport.hpp"
#include "engine/lockstep.hpp"
#include "plant/quarter_car.hpp"
#include "test_support.hpp"

namespace qcar {
namespace {

using testing::scenario_with;

constexpr double kPredictorAgreement = 1e-9;       // z of the ODE form vs the exact sum, m and m/s
constexpr double kPredictorExactness_m = 1e-8;     // DBC vs shifted delay-free SFC, integration tolerance
constexpr double kLinearModelTolerance_N = 1e-6;

SensorSample sensor(std::int64_t k, const Vector4& x) {
  SensorSample s;
  s.step = k;
  Eigen::Map<Vector4>(s.state.data()) = x;
  return s;
}

TEST(Controller, StateFeedbackIsKTimesX) {
  auto sfc = make_controller(scenario_with({"controller.type=sfc"}));
  const Vector4 x(0.01, 0.02, -0.1, 0.3);
  EXPECT_DOUBLE_EQ(sfc->command(sensor(0, x)).force_N, -5000 * 0.01 - 5000 * 0.02 - 300 * -0.1 - 15500 * 0.3);
  auto passive = make_controller(scenario_with({"controller.type=passive"}));
  EXPECT_EQ(passive->command(sensor(0, x)).force_N, 0.0);
}

TEST(Controller, BacksteppingWithoutModelDelayIsStateFeedback) {
  auto dbc = make_controller(scenario_with({"controller.type=dbc", "controller.model_delay=0"}));
  auto sfc = make_controller(scenario_with({"controller.type=sfc"}));
  for (int k = 0; k < 10; ++k) {
    const Vector4 x = Vector4::Random();
    EXPECT_NEAR(dbc->command(sensor(k, x)).force_N, sfc->command(sensor(k, x)).force_N, 1e-9);
  }
}

// z_k of every step of a closed-loop paper run.
std::vector<Vector4> predictor_trace(const Scenario& s) {
  InProcessTransport transport(s);
  const Controller& controller =
      dynamic_cast<const ControllerComponent&>(transport.component("controller")).controller();
  std::vector<Vector4> z;
  run_lockstep(s, transport, [&](const StepRecord&) { z.push_back(controller.predictor_state()); });
  return z;
}

TEST(Controller, OdePredictorAgreesWithExactSum) {
  const auto exact = predictor_trace(load_scenario(testing::paper_scenario_path(), {"controller.predictor=exact"}));
  const auto ode = predictor_trace(load_scenario(testing::paper_scenario_path(), {"controller.predictor=ode"}));
  ASSERT_EQ(exact.size(), ode.size());
  double worst = 0, largest = 0;
  for (std::size_t k = 0; k < exact.size(); ++k) {
    worst = std::max(worst, (exact[k] - ode[k]).cwiseAbs().maxCoeff());
    largest = std::max(largest, exact[k].cwiseAbs().maxCoeff());
  }
  EXPECT_GT(largest, 1e-3) << "the bump must excite the predictor";
  EXPECT_LT(worst, kPredictorAgreement);
}

// States X_k of a run without road input.
std::vector<Vector4> states(const Scenario& s) {
  InProcessTransport transport(s);
  std::vector<Vector4> x;
  run_lockstep(s, transport,
               [&](const StepRecord& r) { x.push_back(Eigen::Map<const Vector4>(r.sensor().state.data())); });
  return x;
}

TEST(Controller, PredictorMakesTheDelayedLoopTheDelayFreeLoopShiftedByD) {
  const std::string x0 = "plant.initial_state=[0.02, 0.05, -0.3, 0.4]";
  for (const char* form : {"controller.predictor=exact", "controller.predictor=ode"}) {
    const Scenario dbc = scenario_with({"road.type=none", x0, "controller.type=dbc", "actuator.delay=0.035",
                                        "controller.model_delay=0.035", form});
    const auto delayed = states(dbc);
    // x(D) = e^{AD} x(0): the actuator outputs nothing before t = D.
    const QuarterCarModel model(dbc.vehicle);
    const Vector4 x_d = matrix_exponential(model.a() * 0.035) * Vector4(0.02, 0.05, -0.3, 0.4);
    EXPECT_LT((delayed[35] - x_d).cwiseAbs().maxCoeff(), kPredictorExactness_m);

    char start[200];
    std::snprintf(start, sizeof start, "plant.initial_state=[%.17g, %.17g, %.17g, %.17g]", x_d(0), x_d(1), x_d(2),
                  x_d(3));
    const auto free = states(scenario_with({"road.type=none", start, "controller.type=sfc", "actuator.delay=0"}));
    double worst = 0;
    for (std::size_t k = 0; k + 35 < delayed.size(); ++k)
      worst = std::max(worst, (delayed[k + 35] - free[k]).head<2>().cwiseAbs().maxCoeff());
    EXPECT_LT(worst, kPredictorExactness_m) << form;
  }
}

TEST(Controller, BacksteppingLinearModelReproducesTheControlLaw) {
  auto dbc = make_controller(scenario_with({"controller.type=dbc", "controller.model_delay=0.012"}));
  const DiscreteLinearSystem sys = dbc->linear_model();
  ASSERT_EQ(sys.states(), 12);
  Eigen::VectorXd c = Eigen::VectorXd::Zero(12);
  for (int k = 0; k < 60; ++k) {
    const Vector4 x = Vector4::Random() * 0.05;
    const double expected = (sys.h * c + sys.j * x)(0);
    c = sys.f * c + sys.g * x;
    EXPECT_NEAR(dbc->command(sensor(k, x)).force_N, expected, kLinearModelTolerance_N);
  }
}

// The O(1) recursion equals the defining sum, for delays from none to 500
// steps, over many steps of irregular commands (10 x the longest delay).
class ExactPredictorDelay : public ::testing::TestWithParam<std::size_t> {};

TEST_P(ExactPredictorDelay, RecursiveUpdateEqualsTheNaiveSum) {
  const std::size_t d = GetParam();
  const Scenario s = scenario_with({});
  const QuarterCarModel model(s.vehicle);
  const ZeroOrderHold zoh = zero_order_hold(model.a(), model.b(), to_seconds(s.run.step_ns));
  ExactPredictor predictor(zoh.phi, zoh.gamma, d);
  CommandHistory history(d);
  double worst = 0, largest = 0;
  for (int k = 0; k < 5000; ++k) {
    const Vector4 naive = predictor.naive_sum(history);
    worst = std::max(worst, (predictor.value() - naive).cwiseAbs().maxCoeff());
    largest = std::max(largest, naive.cwiseAbs().maxCoeff());
    const double u = 2000.0 * std::sin(0.37 * k) + 500.0 * std::cos(0.011 * k * k);
    predictor.push(u, d > 0 ? history.at(d) : 0.0);
    history.push(u);
  }
  if (d == 0) {
    EXPECT_EQ(largest, 0.0);
  } else {
    EXPECT_GT(largest, 1e-4);
  }
  EXPECT_LE(worst, 1e-12 * std::max(largest, 1.0));
}

INSTANTIATE_TEST_SUITE_P(Delays, ExactPredictorDelay, ::testing::Values(0, 1, 2, 35, 500));

TEST(CommandHistory, ReturnsPastCommandsByAge) {
  CommandHistory history(3);
  EXPECT_EQ(history.at(1), 0.0);
  for (double u : {1.0, 2.0, 3.0, 4.0}) history.push(u);
  EXPECT_EQ(history.at(1), 4.0);
  EXPECT_EQ(history.at(2), 3.0);
  EXPECT_EQ(history.at(3), 2.0);
}

}  // namespace
}  // namespace qcar
