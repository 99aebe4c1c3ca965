// qcar-link: one network link of a real-time run as its own DDS participant
// (run.wall_clock_links = "qcar-link"). Its binding forwards each sample of
// the link after a wall-clock delay drawn from the link's model
// (network.<link>.*), or drops it as lost; the relay node republishes it
// unchanged.
#include <memory>
#include <optional>
#include <string>

#include "common/network_link.hpp"
#include "dds/relay_node.hpp"

namespace qcar {
namespace {

template <typename Wire>
class LinkBinding final : public dds::RelayBinding<Wire> {
 public:
  // Which link: its role, the producer's topic and role, what it
  // republishes, the receiver, and its model in the scenario.
  struct Route {
    std::int32_t role;
    const char* input_topic;
    std::int32_t producer;
    const char* output_topic;
    std::int32_t consumer;
    NetworkLinkConfig NetworkConfig::*model;
  };
  explicit LinkBinding(const Route& route) : route_(route) {}

  std::int32_t role() const override { return route_.role; }
  const char* output_topic() const override { return route_.output_topic; }
  void prepare(const Scenario& scenario) override {
    if (!scenario.run.link_processes)
      throw InputError("the run does not use qcar-link relays (run.wall_clock_links = \"receiver\")");
    const NetworkLinkConfig& config = scenario.network.*route_.model;
    link_.emplace(config, scenario.run.step_ns);
    realtime_scale_ = scenario.run.realtime_scale;
  }
  dds::InputPort input() const override { return {route_.input_topic, route_.producer, nullptr}; }
  dds::OutputPort output() const override { return {route_.consumer, false}; }

  std::optional<std::int64_t> forward_delay_ns(const Wire&) override {
    return link_->draw_wall_clock_delay_ns(realtime_scale_);
  }

 private:
  Route route_;
  std::optional<NetworkLink> link_;
  double realtime_scale_ = 1;
};

}  // namespace
}  // namespace qcar

int main(int argc, char** argv) {
  using qcar::LinkBinding;
  qcar::dds::NodeOptions options;
  std::string link;
  CLI::App app{
      "qcar-link: relays one network link of a real-time qcar run (run.wall_clock_links = \"qcar-link\"), "
      "republishing each sample after the wall-clock delay its network.<link>.* model draws"};
  app.add_option("--link", link, "Which link: sensor (plant -> controller) or command (controller -> actuator)")
      ->required()
      ->check(CLI::IsMember({"sensor", "command"}));
  qcar::dds::add_participant_options(app, options);
  app.footer(
      "Example:\n  qcar-link --link command --run lab1   # then: qcar run SCENARIO --attach --run lab1 --set "
      "run.pacing=realtime --set run.wall_clock_links=qcar-link --out DIR");
  if (const int code = qcar::dds::parse_command_line(app, argc, argv); code >= 0) return code;
  if (link == "sensor")
    return qcar::dds::serve_relay<qcar_SensorSample>("qcar-link", options, [] {
      return std::make_unique<LinkBinding<qcar_SensorSample>>(LinkBinding<qcar_SensorSample>::Route{
          qcar_ROLE_SENSOR_LINK, qcar::dds::kSensorTopic, qcar_ROLE_PLANT, qcar::dds::kSensorDeliveredTopic,
          qcar_ROLE_CONTROLLER, &qcar::NetworkConfig::sensor});
    });
  return qcar::dds::serve_relay<qcar_ForceSample>("qcar-link", options, [] {
    return std::make_unique<LinkBinding<qcar_ForceSample>>(LinkBinding<qcar_ForceSample>::Route{
        qcar_ROLE_COMMAND_LINK, qcar::dds::kForceCommandTopic, qcar_ROLE_CONTROLLER,
        qcar::dds::kForceCommandDeliveredTopic, qcar_ROLE_ACTUATOR, &qcar::NetworkConfig::command});
  });
}
