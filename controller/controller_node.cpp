// qcar-controller: the control law as a DDS participant. Its binding:
// sensor sample X_j in (the one its grant names), force command U_k out.
#include <memory>
#include <optional>

#include "controller/controller.hpp"
#include "dds/participant_main.hpp"

namespace qcar {
namespace {

class ControllerBinding final : public dds::Binding<qcar_SensorSample, qcar_ForceSample> {
 public:
  std::int32_t role() const override { return qcar_ROLE_CONTROLLER; }
  void prepare(const Scenario& scenario) override {
    controller_ = make_controller(scenario);
    realtime_ = scenario.run.pacing == Pacing::kRealtime;
  }
  std::int64_t lead_steps() const override { return controller_->lead_steps(); }
  void on_preview(const RoadPreviewSample& s) override { controller_->preview(s); }
  dds::ExitCounts exit_counts() const override {
    if (controller_->preview_steps() < 0 || !realtime_) return {};
    return {{"preview_short", controller_->shortened_previews()},
            {"preview_commands", commands_},
            {"preview_horizon", controller_->preview_steps()}};
  }

  std::optional<qcar_ForceSample> act(const qcar_StepGrant& g, const dds::Delivered<qcar_SensorSample>& in) override {
    SensorSample state = dds::from_wire(in.sample);
    state.step = g.grant_step;  // the state of in.step, used at this step
    state.measured_step = in.step;  // -1: none, the equilibrium
    state.time_ns = g.sim_time_ns;
    ++commands_;
    return dds::force_output(controller_->command(state), in);
  }

 private:
  std::unique_ptr<Controller> controller_;
  bool realtime_ = false;
  std::int64_t commands_ = 0;
};

}  // namespace
}  // namespace qcar

int main(int argc, char** argv) {
  return qcar::dds::participant_main<qcar_SensorSample, qcar_ForceSample>(
      qcar_ROLE_CONTROLLER, argc, argv, [] { return std::make_unique<qcar::ControllerBinding>(); });
}
