// Lockstep transport that calls the three component libraries directly,
// in this process, and delivers each link's samples from the outputs it
// has kept, as the schedule names them. Same components and the same loop
// as the DDS run, and the same words when a component fails ("the plant
// reported an error at step 12: ..."), as the orchestrator says of a
// participant over DDS.
#pragma once

#include <memory>
#include <string>

#include "actuator/transport_delay.hpp"
#include "controller/controller.hpp"
#include "engine/lockstep.hpp"
#include "engine/step_window.hpp"
#include "plant/plant.hpp"

namespace qcar {

class InProcessTransport final : public LockstepTransport {
 public:
  explicit InProcessTransport(const Scenario& scenario);

  SensorSample plant_sample(std::int64_t step) override;
  ForceSample controller_command(const StepSchedule& step) override;
  ForceSample actuator_apply(const StepSchedule& step) override;
  void plant_advance(const ForceSample& applied) override;

  const Controller& controller() const { return *controller_; }

 private:
  QuarterCarPlant plant_;
  TransportDelayActuator actuator_;
  std::unique_ptr<Controller> controller_;
  TimeNs step_ns_;
  // What each link can still deliver: its outputs up to its longest delay back.
  StepWindow<SensorSample> sensors_;
  StepWindow<ForceSample> commands_;
  HeldSample<SensorSample> held_sensor_;
  HeldSample<ForceSample> held_command_;
};

}  // namespace qcar
