// Lockstep transport that calls the three component libraries directly,
// in this process. Same components and the same loop as the DDS run.
#pragma once

#include <memory>

#include "actuator/transport_delay.hpp"
#include "controller/controller.hpp"
#include "orchestrator/lockstep.hpp"
#include "plant/plant.hpp"

namespace qcar {

class InProcessTransport final : public LockstepTransport {
 public:
  explicit InProcessTransport(const Scenario& scenario);

  SensorSample plant_sample(std::int64_t step) override { return plant_.sample(step); }
  ForceSample controller_command(const SensorSample& delivered, std::int64_t source_step) override {
    ForceSample command = controller_->command(delivered);
    command.source_step = source_step;
    return command;
  }
  ForceSample actuator_apply(const ForceSample& delivered, std::int64_t source_step) override {
    ForceSample applied = actuator_.apply(delivered);
    applied.source_step = source_step;
    return applied;
  }
  void plant_advance(const ForceSample& applied) override { plant_.advance(applied); }

  const Controller& controller() const { return *controller_; }

 private:
  QuarterCarPlant plant_;
  TransportDelayActuator actuator_;
  std::unique_ptr<Controller> controller_;
};

}  // namespace qcar
