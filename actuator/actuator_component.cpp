// The actuator in an in-process run (common/in_process_component.hpp).
#include "actuator/transport_delay.hpp"
#include "common/in_process_component.hpp"

namespace qcar {
namespace {

class ActuatorComponent final : public InProcessComponent {
 public:
  explicit ActuatorComponent(const Scenario& s) : actuator_(s.actuator, s.run.step_ns) {}

  StageSample act(std::int32_t, std::int64_t, const StageSample& delivered) override {
    return actuator_.apply(std::get<ForceSample>(delivered));
  }

 private:
  TransportDelayActuator actuator_;
};

}  // namespace

InProcessEntry in_process_actuator() {
  return {"actuator", [](const Scenario& s) -> std::unique_ptr<InProcessComponent> {
            return std::make_unique<ActuatorComponent>(s);
          }};
}

}  // namespace qcar
