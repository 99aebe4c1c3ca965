// Lockstep transport that calls the three component libraries directly,
// in this process. Same components and the same loop as the DDS run, and
// the same words when a component fails ("the plant reported an error at
// step 12: ..."), as the orchestrator says of a participant over DDS.
#pragma once

#include <memory>
#include <stdexcept>
#include <string>

#include "actuator/transport_delay.hpp"
#include "controller/controller.hpp"
#include "orchestrator/lockstep.hpp"
#include "plant/plant.hpp"

namespace qcar {

namespace detail {
// Runs a component's call; its failure gets the role and step in front.
template <typename F>
auto as_role(const char* role, std::int64_t step, F&& f) {
  try {
    return f();
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string("the ") + role + " reported an error at step " + std::to_string(step) + ": " +
                             e.what());
  }
}
}  // namespace detail

class InProcessTransport final : public LockstepTransport {
 public:
  explicit InProcessTransport(const Scenario& scenario);

  SensorSample plant_sample(std::int64_t step) override {
    return detail::as_role("plant", step, [&] { return plant_.sample(step); });
  }
  ForceSample controller_command(const SensorSample& delivered, std::int64_t source_step) override {
    ForceSample command = detail::as_role("controller", delivered.step, [&] { return controller_->command(delivered); });
    command.source_step = source_step;
    return command;
  }
  ForceSample actuator_apply(const ForceSample& delivered, std::int64_t source_step) override {
    ForceSample applied = detail::as_role("actuator", delivered.step, [&] { return actuator_.apply(delivered); });
    applied.source_step = source_step;
    return applied;
  }
  void plant_advance(const ForceSample& applied) override {
    detail::as_role("plant", applied.step, [&] {
      plant_.advance(applied);
      return 0;
    });
  }

  const Controller& controller() const { return *controller_; }

 private:
  QuarterCarPlant plant_;
  TransportDelayActuator actuator_;
  std::unique_ptr<Controller> controller_;
};

}  // namespace qcar
