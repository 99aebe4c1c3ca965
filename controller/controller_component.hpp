// The controller in an in-process run (common/in_process_component.hpp);
// its class is public so that tests can read the controller's state.
#pragma once

#include <memory>

#include "common/in_process_component.hpp"
#include "controller/controller.hpp"

namespace qcar {

class ControllerComponent final : public InProcessComponent {
 public:
  explicit ControllerComponent(const Scenario& scenario) : controller_(make_controller(scenario)) {}

  StageSample act(std::int32_t, std::int64_t, const StageSample& delivered) override {
    return controller_->command(std::get<SensorSample>(delivered));
  }
  void take_ahead(const RoadPreviewSample& r) override { controller_->preview(r); }

  const Controller& controller() const { return *controller_; }

 private:
  std::unique_ptr<Controller> controller_;
};

InProcessEntry in_process_controller();

}  // namespace qcar
