// The in-process transport (engine/in_process_transport.hpp): it hands each
// receiver the sample the schedule names, restamped with the step, zero for
// none, and puts the role and step in front of a component's failure.
#include "engine/in_process_transport.hpp"

#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "common/run_graph.hpp"
#include "controller/controller.hpp"
#include "test_support.hpp"

namespace qcar {
namespace {

// A state feedback (stateless, so a fresh one is the reference) over a
// sensor link that may deliver samples up to 3 steps old, from a state
// away from equilibrium, so that the steps' states differ.
Scenario sfc_over_a_delayed_link() {
  return testing::scenario_with({"controller.type=sfc", "network.sensor.delay=0.003", "run.duration=0.02",
                                 "plant.initial_state=[0.01, 0.02, 0, 0]"});
}

// The stage of the graph that consumes `connection` (stage 0: the plant's sample).
std::size_t stage_into(const char* connection) {
  return static_cast<std::size_t>(graph::consumer_stage(graph::connection_index(connection)));
}

// Built by name only: a field added to StepSchedule cannot shift the others.
static_assert(!std::is_aggregate_v<StepSchedule>, "StepSchedule must not be initialised by position");

// Step `step`'s schedule: the sensor and command samples it names, and an advance after it.
StepSchedule named(std::int64_t step, std::int64_t sensor_input_step, std::int64_t command_input_step) {
  StepSchedule s(step);
  s.input_steps[stage_into("sensor")] = sensor_input_step;
  s.input_steps[stage_into("command")] = command_input_step;
  s.input_steps[stage_into("applied")] = step;
  s.advance = true;
  return s;
}

SensorSample plant_sample(InProcessTransport& transport, std::int64_t step) {
  return std::get<SensorSample>(transport.act(0, named(step, -1, -1)));
}
ForceSample controller_command(InProcessTransport& transport, const StepSchedule& step) {
  return std::get<ForceSample>(transport.act(stage_into("sensor"), step));
}
ForceSample actuator_apply(InProcessTransport& transport, const StepSchedule& step) {
  return std::get<ForceSample>(transport.act(stage_into("command"), step));
}
// The plant advances on the actuator's output of this step.
void plant_advance(InProcessTransport& transport, std::int64_t step) {
  EXPECT_TRUE(std::holds_alternative<std::monostate>(transport.act(stage_into("applied"), named(step, -1, -1))));
}

// Steps 0..last of the plant, the actuator applying zero (it is named no command).
std::vector<SensorSample> sample_through(InProcessTransport& transport, std::int64_t last) {
  std::vector<SensorSample> samples;
  for (std::int64_t k = 0; k <= last; ++k) {
    samples.push_back(plant_sample(transport, k));
    actuator_apply(transport, named(k, -1, -1));
    if (k < last) plant_advance(transport, k);
  }
  return samples;
}

TEST(InProcessTransport, TheControllerGetsTheSampleTheScheduleNamesRestampedWithTheStep) {
  const Scenario s = sfc_over_a_delayed_link();
  InProcessTransport transport(s);
  const std::vector<SensorSample> samples = sample_through(transport, 5);
  ASSERT_NE(samples[2].state, samples[5].state);
  const ForceSample command = controller_command(transport, named(5, 2, -1));
  SensorSample delivered = samples[2];
  delivered.step = 5;
  delivered.time_ns = 5 * s.run.step_ns;
  EXPECT_EQ(command.force_N, make_controller(s)->command(delivered).force_N);
  EXPECT_EQ(command.input_step, 2);
  EXPECT_EQ(command.step, 5);
}

TEST(InProcessTransport, NoSampleNamedIsTheEquilibriumMeasuredAtNoStep) {
  const Scenario s = sfc_over_a_delayed_link();
  InProcessTransport transport(s);
  plant_sample(transport, 0);
  const ForceSample command = controller_command(transport, named(0, -1, -1));
  SensorSample zero;
  zero.step = 0;
  zero.measured_step = -1;
  EXPECT_EQ(command.force_N, make_controller(s)->command(zero).force_N);
  EXPECT_EQ(command.input_step, -1);
  // The actuator, named no command, says so.
  EXPECT_EQ(actuator_apply(transport, named(0, -1, -1)).input_step, -1);
}

TEST(InProcessTransport, TheActuatorTakesTheCommandTheScheduleNames) {
  const Scenario s = testing::scenario_with({"controller.type=sfc", "actuator.delay=0", "run.duration=0.01"});
  InProcessTransport transport(s);
  for (std::int64_t k = 0; k <= 3; ++k) {
    plant_sample(transport, k);
    const ForceSample command = controller_command(transport, named(k, k, k));
    // With no actuator delay the applied force is the command it was named.
    const ForceSample applied = actuator_apply(transport, named(k, k, k));
    EXPECT_EQ(applied.force_N, command.force_N) << "step " << k;
    EXPECT_EQ(applied.input_step, k);
    EXPECT_EQ(command.input_step, k);
    if (k < 3) plant_advance(transport, k);
  }
}

TEST(InProcessTransport, ASampleNamedAgainIsHeldAfterItLeftTheLinksWindow) {
  // The link keeps 3 steps back; step 0's sample, taken at step 1, is named
  // again at step 6 (a held sample: nothing newer came), long after.
  const Scenario s = sfc_over_a_delayed_link();
  InProcessTransport transport(s);
  const std::vector<SensorSample> samples = sample_through(transport, 6);
  const ForceSample first = controller_command(transport, named(1, 0, -1));
  const ForceSample again = controller_command(transport, named(6, 0, -1));
  EXPECT_EQ(again.force_N, first.force_N);
  EXPECT_EQ(again.input_step, 0);
}

}  // namespace
}  // namespace qcar
