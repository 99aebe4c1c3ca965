// qcar-link: one network link of a real-time run as its own DDS participant
// (run.wall_clock_links = "qcar-link"). Its binding forwards each sample of
// the link after a wall-clock delay drawn from the link's model
// (network.<link>.*), or drops it as lost; the relay node republishes it
// unchanged.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/network_link.hpp"
#include "dds/connections.hpp"
#include "dds/relay_node.hpp"

namespace qcar {
namespace {

template <typename Wire>
class LinkBinding final : public dds::RelayBinding<Wire> {
 public:
  // The relay of `connection` (dds/connections.hpp), which names its route and model.
  explicit LinkBinding(const dds::Connection& connection) : connection_(connection) {}

  std::int32_t role() const override { return connection_.relay; }
  void prepare(const Scenario& scenario) override {
    if (!dds::relayed(connection_, scenario))
      throw InputError("the run does not use qcar-link relays (run.wall_clock_links = \"receiver\")");
    link_.emplace(scenario.network.*connection_.model, scenario.run.step_ns);
    realtime_scale_ = scenario.run.realtime_scale;
  }

  std::optional<std::int64_t> forward_delay_ns(const Wire&) override {
    return link_->draw_wall_clock_delay_ns(realtime_scale_);
  }

 private:
  const dds::Connection& connection_;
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
  std::vector<std::string> relayable;
  for (const qcar::dds::Connection& c : qcar::dds::connections())
    if (c.relay != 0) relayable.push_back(c.name);
  app.add_option("--link", link, "Which link: sensor (plant -> controller) or command (controller -> actuator)")
      ->required()
      ->check(CLI::IsMember(relayable));
  qcar::dds::add_participant_options(app, options);
  app.footer(
      "Example:\n  qcar-link --link command --run lab1   # then: qcar run SCENARIO --attach --run lab1 --set "
      "run.pacing=realtime --set run.wall_clock_links=qcar-link --out DIR");
  if (const int code = qcar::dds::parse_command_line(app, argc, argv); code >= 0) return code;
  const qcar::dds::Connection& connection = *qcar::dds::connection_named(link);
  int code = 1;
  qcar::dds::with_wire_type(connection.kind, [&](auto wire) {
    using Wire = decltype(wire);
    code = qcar::dds::serve_relay<Wire>("qcar-link", options,
                                        [&] { return std::make_unique<LinkBinding<Wire>>(connection); });
  });
  return code;
}
