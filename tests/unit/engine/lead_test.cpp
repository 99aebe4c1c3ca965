// The lead each component declares (lead_steps()): its output k depends on
// its inputs up to k - lead only. Each test perturbs input j and checks
// that no output before j + lead changes, bit for bit, and that output
// j + lead does.
#include <gtest/gtest.h>

#include <array>
#include <random>
#include <vector>

#include "actuator/transport_delay.hpp"
#include "controller/controller.hpp"
#include "plant/plant.hpp"
#include "test_support.hpp"

namespace qcar {
namespace {

constexpr TimeNs kStep_ns = 1'000'000;
constexpr std::size_t kSteps = 200;
constexpr std::size_t kPerturbed = 60;  // j

std::vector<double> random_values(double range, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> dist(-range, range);
  std::vector<double> v(kSteps);
  for (auto& x : v) x = dist(rng);
  return v;
}

// `run` maps the inputs to the outputs; `perturb` changes input j.
template <typename Input, typename Run, typename Perturb>
void expect_lead(std::int64_t lead, std::vector<Input> inputs, Run run, Perturb perturb) {
  ASSERT_LT(kPerturbed + static_cast<std::size_t>(lead), kSteps);
  const auto base = run(inputs);
  perturb(inputs[kPerturbed]);
  const auto perturbed = run(inputs);
  const std::size_t first = kPerturbed + static_cast<std::size_t>(lead);
  for (std::size_t k = 0; k < first; ++k)
    EXPECT_EQ(base[k], perturbed[k]) << "output " << k << " changed, before j + lead = " << first;
  EXPECT_NE(base[first], perturbed[first]) << "output j + lead = " << first << " did not change";
}

void expect_actuator_lead(const ActuatorConfig& config, std::int64_t expected_lead, double range = 3000,
                          double bump = 1000) {
  const std::int64_t lead = TransportDelayActuator(config, kStep_ns).lead_steps();
  EXPECT_EQ(lead, expected_lead);
  const auto run = [&](const std::vector<double>& commands) {
    TransportDelayActuator actuator(config, kStep_ns);
    std::vector<double> out;
    for (std::size_t k = 0; k < commands.size(); ++k)
      out.push_back(actuator.apply({static_cast<std::int64_t>(k), 0, commands[k]}).force_N);
    return out;
  };
  expect_lead(lead, random_values(range, 7), run, [&](double& u) { u += bump; });
}

ActuatorConfig actuator(double delay_s, std::int64_t cells = 0, double courant = 1.0, double lag_s = 0,
                        double limit_N = 0) {
  return {seconds_to_ns(delay_s), cells, courant, lag_s, limit_N};
}

TEST(Lead, TheExactShiftLeadsByItsDelay) { expect_actuator_lead(actuator(0.035), 35); }

// Upwind moves a command one cell per sub-step: with N cells and m
// sub-steps it reaches the outlet floor(N / m) steps later.
TEST(Lead, TheUpwindGridLeadsLessAtCourantOneHalf) {
  const ActuatorConfig config = actuator(0.035, 0, 0.5);  // 35 cells, 2 sub-steps
  ASSERT_EQ(TransportDelayActuator(config, kStep_ns).substeps(), 2);
  expect_actuator_lead(config, 17);
}

TEST(Lead, TheUpwindGridLeadsLessAtCourantPointNine) {
  const ActuatorConfig config = actuator(0.035, 70, 0.9);  // 70 cells, 3 sub-steps: c = 2/3
  ASSERT_EQ(TransportDelayActuator(config, kStep_ns).substeps(), 3);
  expect_actuator_lead(config, 23);
}

TEST(Lead, TheLagKeepsTheLead) { expect_actuator_lead(actuator(0.035, 0, 1.0, 0.005), 35); }

TEST(Lead, TheLimitKeepsTheLeadBelowSaturation) {
  // Commands and the perturbation stay within the limit, where it allows a change.
  expect_actuator_lead(actuator(0.035, 0, 1.0, 0, 500), 35, 200, 100);
}

TEST(Lead, WithoutDelayTheCommandPassesAtOnce) { expect_actuator_lead(actuator(0), 0); }

// U_k depends on X_k itself: a controller has lead 0.
TEST(Lead, TheControllerActsOnTheStateOfItsOwnStep) {
  for (const char* type : {"sfc", "dbc"}) {
    SCOPED_TRACE(type);
    const Scenario s = testing::scenario_with({std::string("controller.type=") + type});
    const std::int64_t lead = make_controller(s)->lead_steps();
    EXPECT_EQ(lead, 0);
    const auto values = random_values(0.05, 11);
    std::vector<SensorSample> states(kSteps);
    for (std::size_t k = 0; k < kSteps; ++k) {
      states[k].step = static_cast<std::int64_t>(k);
      states[k].time_ns = static_cast<TimeNs>(k) * kStep_ns;
      states[k].state = {values[k] / 10, values[k], 0, 0};
    }
    const auto run = [&](const std::vector<SensorSample>& in) {
      auto controller = make_controller(s);
      std::vector<double> out;
      for (const SensorSample& x : in) out.push_back(controller->command(x).force_N);
      return out;
    };
    expect_lead(lead, states, run, [](SensorSample& x) { x.state[1] += 0.01; });
  }
}

// X_k depends on the applied forces up to u_{k-1}: the plant has lead 1.
TEST(Lead, ThePlantsStateLagsItsForceByOneStep) {
  for (const char* integrator : {"cvode", "exact"}) {
    SCOPED_TRACE(integrator);
    const Scenario s = testing::scenario_with({std::string("plant.integrator=") + integrator});
    const std::int64_t lead = QuarterCarPlant(s).lead_steps();
    EXPECT_EQ(lead, 1);
    const auto run = [&](const std::vector<double>& forces) {
      QuarterCarPlant plant(s);
      std::vector<std::array<double, 4>> out;
      for (std::size_t k = 0; k < forces.size(); ++k) {
        out.push_back(plant.sample(static_cast<std::int64_t>(k)).state);
        plant.advance({static_cast<std::int64_t>(k), static_cast<TimeNs>(k) * kStep_ns, forces[k]});
      }
      return out;
    };
    expect_lead(lead, random_values(500, 3), run, [](double& u) { u += 200; });
  }
}

}  // namespace
}  // namespace qcar
