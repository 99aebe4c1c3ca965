#include "engine/in_process_transport.hpp"

#include <string>

#include "common/errors.hpp"

namespace qcar {
namespace {

// Runs a component's call; its failure gets the role and step in front.
template <typename F>
auto as_role(const char* role, std::int64_t step, F&& f) {
  try {
    return f();
  } catch (const std::exception& e) {
    throw RunAborted(std::string("the ") + role + " reported an error at step " + std::to_string(step) + ": " +
                     e.what());
  }
}

}  // namespace

InProcessTransport::InProcessTransport(const Scenario& s)
    : plant_(s),
      actuator_(s.actuator, s.run.step_ns),
      controller_(make_controller(s)),
      step_ns_(s.run.step_ns),
      sensors_(s.network.sensor.max_delay_ns / s.run.step_ns),
      commands_(s.network.command.max_delay_ns / s.run.step_ns) {}

SensorSample InProcessTransport::plant_sample(std::int64_t step) {
  const SensorSample sample = as_role("plant", step, [&] { return plant_.sample(step); });
  sensors_.push(step, sample);
  return sample;
}

ForceSample InProcessTransport::controller_command(const StepSchedule& step) {
  QCAR_DEMAND(step.sensor_input_step != kNewestArrived);  // real-time pacing runs over DDS only
  SensorSample delivered;  // zero: the equilibrium, measured at no step
  delivered.measured_step = -1;
  if (step.sensor_input_step >= 0)
    delivered = held_sensor_.take(step.sensor_input_step, sensors_);  // measured at its step
  delivered.step = step.step;
  delivered.time_ns = step.step * step_ns_;
  // The plant measures the road P steps ahead: through k + P by step k.
  if (const std::int64_t ahead = controller_->preview_steps(); ahead >= 0)
    for (const RoadPreviewSample& r : plant_.road_preview_through(step.step + ahead)) controller_->preview(r);
  ForceSample command = as_role("controller", step.step, [&] { return controller_->command(delivered); });
  command.input_step = step.sensor_input_step;
  commands_.push(step.step, command);
  return command;
}

ForceSample InProcessTransport::actuator_apply(const StepSchedule& step) {
  QCAR_DEMAND(step.command_input_step != kNewestArrived);
  ForceSample delivered{step.step, step.step * step_ns_, 0.0};
  if (step.command_input_step >= 0) delivered.force_N = held_command_.take(step.command_input_step, commands_).force_N;
  ForceSample applied = as_role("actuator", step.step, [&] { return actuator_.apply(delivered); });
  applied.input_step = step.command_input_step;
  return applied;
}

void InProcessTransport::plant_advance(const ForceSample& applied) {
  as_role("plant", applied.step, [&] {
    plant_.advance(applied);
    return 0;
  });
}

}  // namespace qcar
