// qcar-link: one network link of a real-time run as its own DDS participant
// (run.wall_clock_links = "qcar-link"). Its binding forwards each sample of
// the link after a wall-clock delay drawn from the link's model
// (network.<link>.*), or drops it as lost; the generic node republishes it
// unchanged.
#include <memory>
#include <optional>
#include <string>

#include "common/network_link.hpp"
#include "dds/component_node.hpp"

namespace qcar {
namespace {

template <typename Wire>
class LinkBinding final : public dds::Binding<Wire, Wire> {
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
    delay_s_ = to_seconds(config.delay_ns);
    max_delay_s_ = to_seconds(config.max_delay_ns);
    realtime_scale_ = scenario.run.realtime_scale;
  }
  dds::InputPort input() const override { return {route_.input_topic, route_.producer, nullptr}; }
  dds::OutputPort output() const override { return {route_.consumer, false}; }

  bool performs(std::int32_t) const override { return false; }
  bool consumes(std::int32_t) const override { return false; }
  std::optional<Wire> act(const qcar_StepGrant&, const dds::Delivered<Wire>&) override { return std::nullopt; }

  bool forwards() const override { return true; }
  std::optional<std::int64_t> forward_delay_ns(const Wire&) override {
    const LinkDraw d = link_->draw();
    const double delay_s = delay_s_ + d.extra_delay_s;
    if (d.lost || delay_s > max_delay_s_) return std::nullopt;
    return static_cast<std::int64_t>(delay_s * realtime_scale_ * 1e9);
  }

 private:
  Route route_;
  std::optional<NetworkLink> link_;
  double delay_s_ = 0, max_delay_s_ = 0, realtime_scale_ = 1;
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
    return qcar::dds::serve<qcar_SensorSample, qcar_SensorSample>("qcar-link", options, [] {
      return std::make_unique<LinkBinding<qcar_SensorSample>>(LinkBinding<qcar_SensorSample>::Route{
          qcar_ROLE_SENSOR_LINK, qcar::dds::kSensorTopic, qcar_ROLE_PLANT, qcar::dds::kSensorDeliveredTopic,
          qcar_ROLE_CONTROLLER, &qcar::NetworkConfig::sensor});
    });
  return qcar::dds::serve<qcar_ForceSample, qcar_ForceSample>("qcar-link", options, [] {
    return std::make_unique<LinkBinding<qcar_ForceSample>>(LinkBinding<qcar_ForceSample>::Route{
        qcar_ROLE_COMMAND_LINK, qcar::dds::kForceCommandTopic, qcar_ROLE_CONTROLLER,
        qcar::dds::kForceCommandDeliveredTopic, qcar_ROLE_ACTUATOR, &qcar::NetworkConfig::command});
  });
}
