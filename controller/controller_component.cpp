#include "controller/controller_component.hpp"

namespace qcar {

InProcessEntry in_process_controller() {
  return {"controller", [](const Scenario& s) -> std::unique_ptr<InProcessComponent> {
            return std::make_unique<ControllerComponent>(s);
          }};
}

}  // namespace qcar
