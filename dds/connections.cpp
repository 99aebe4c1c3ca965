#include "dds/connections.hpp"

#include <algorithm>
#include <string>

#include "common/errors.hpp"

namespace qcar::dds {

namespace {

const Connection& find(std::int32_t Connection::*end, std::int32_t role, const char* what) {
  for (const Connection& c : connections())
    if (c.ahead_steps == nullptr && c.*end == role) return c;
  throw Error(std::string("no connection ") + what + " role " + std::to_string(role));
}

}  // namespace

const Connection& connection_from(std::int32_t producer) { return find(&Connection::producer, producer, "from"); }
const Connection& connection_into(std::int32_t consumer) { return find(&Connection::consumer, consumer, "into"); }
const Connection& connection_relayed_by(std::int32_t relay) { return find(&Connection::relay, relay, "relayed by"); }

const Connection* connection_named(const std::string& name) {
  for (const Connection& c : connections())
    if (name == c.name) return &c;
  return nullptr;
}

bool relayed(const Connection& c, const Scenario& scenario) {
  return c.relay != 0 && scenario.run.wall_clock_links == WallClockLinks::kQcarLink;
}

InputPort input_port(std::int32_t role, const Scenario& scenario) {
  const Connection& c = connection_into(role);
  const NetworkLinkConfig* link = c.model != nullptr ? &(scenario.network.*c.model) : nullptr;
  if (relayed(c, scenario)) return {c.delivered_topic, c.relay, link};
  return {c.topic, c.producer, link};
}

OutputPort output_port(std::int32_t role, const Scenario& scenario) {
  const Connection& c = connection_from(role);
  return {relayed(c, scenario) ? c.relay : c.consumer, true};
}

InputPort relay_input_port(std::int32_t relay) {
  const Connection& c = connection_relayed_by(relay);
  return {c.topic, c.producer, nullptr};
}

OutputPort relay_output_port(std::int32_t relay) { return {connection_relayed_by(relay).consumer, false}; }

std::optional<AheadPort> ahead_port(std::int32_t role, const Scenario& scenario) {
  for (const Connection& c : connections()) {
    if (c.ahead_steps == nullptr || (c.producer != role && c.consumer != role)) continue;
    const std::int64_t horizon = c.ahead_steps(scenario);
    if (horizon < 0) continue;
    const bool publishes = c.producer == role;
    return AheadPort{c.topic, publishes ? c.consumer : c.producer, publishes, !publishes, horizon};
  }
  return std::nullopt;
}

std::vector<std::int32_t> run_roles(const Scenario& scenario) {
  std::vector<std::int32_t> roles;
  const auto add = [&](std::int32_t role) {
    if (std::find(roles.begin(), roles.end(), role) == roles.end()) roles.push_back(role);
  };
  for (const Connection& c : connections()) add(c.producer);
  for (const Connection& c : connections()) add(c.consumer);
  for (const Connection& c : connections())
    if (relayed(c, scenario)) add(c.relay);
  return roles;
}

}  // namespace qcar::dds
