// qcar-actuator: the transport-delay actuator as a DDS participant. Its
// binding: force command U_i in (the one its grant names), applied force
// u_k out.
#include <memory>
#include <optional>

#include "actuator/transport_delay.hpp"
#include "dds/component_node.hpp"

namespace qcar {
namespace {

class ActuatorBinding final : public dds::Binding<qcar_ForceSample, qcar_ForceSample> {
 public:
  std::int32_t role() const override { return qcar_ROLE_ACTUATOR; }
  const char* output_topic() const override { return dds::kAppliedForceTopic; }
  void prepare(const Scenario& scenario) override {
    actuator_.emplace(scenario.actuator, scenario.run.step_ns);
    relayed_ = scenario.run.link_processes;
    link_ = &scenario.network.command;
  }
  // With qcar-link relays the command link's relay republishes the controller's commands.
  dds::InputPort input() const override {
    return relayed_ ? dds::InputPort{dds::kForceCommandDeliveredTopic, qcar_ROLE_COMMAND_LINK, link_}
                    : dds::InputPort{dds::kForceCommandTopic, qcar_ROLE_CONTROLLER, link_};
  }
  dds::OutputPort output() const override { return {qcar_ROLE_PLANT, true}; }
  std::int64_t lead_steps() const override { return actuator_->lead_steps(); }

  bool performs(std::int32_t action) const override { return action == qcar_ACTION_ACTUATOR_APPLY; }
  bool consumes(std::int32_t) const override { return true; }

  std::optional<qcar_ForceSample> act(const qcar_StepGrant& g, const dds::Delivered<qcar_ForceSample>& in) override {
    return dds::force_output(actuator_->apply({g.grant_step, g.sim_time_ns, in.sample.force_n}), in);
  }

 private:
  std::optional<TransportDelayActuator> actuator_;
  bool relayed_ = false;
  const NetworkLinkConfig* link_ = nullptr;
};

}  // namespace
}  // namespace qcar

int main(int argc, char** argv) {
  return qcar::dds::participant_main<qcar_ForceSample, qcar_ForceSample>(
      qcar_ROLE_ACTUATOR, argc, argv, [] { return std::make_unique<qcar::ActuatorBinding>(); });
}
