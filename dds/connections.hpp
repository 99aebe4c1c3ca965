// The participants' view of the run's connections (common/run_graph.cpp):
// which role's output reaches which role, on which topic, over which of the
// scenario's network links, and with qcar-link relays
// (run.wall_clock_links = "qcar-link") through which relay and the topic it
// republishes on. The participants' ports, the relays' routes, the DDS
// transport's readers and the launcher's processes are all read from it.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "common/network_link.hpp"
#include "common/run_graph.hpp"
#include "common/scenario.hpp"

namespace qcar::dds {

using graph::Connection;
using graph::connections;

// The lockstep connection `role` produces on, consumes from, or relays;
// Error for none (a role that is not in the table).
const Connection& connection_from(std::int32_t producer);
const Connection& connection_into(std::int32_t consumer);
const Connection& connection_relayed_by(std::int32_t relay);
// The connection named `name` (qcar-link --link NAME); nullptr for none.
const Connection* connection_named(const std::string& name);

// Whether the scenario runs a connection through its relay.
bool relayed(const Connection& c, const Scenario& scenario);

// Where a role's input comes from, once the run configuration is known.
struct InputPort {
  const char* topic = "";
  std::int32_t producer = 0;  // the role whose writer alone is heard (docs/protocol.md, "Identity")
  // The network link it arrives over: how long samples stay usable, whether
  // a missing one is held, and in real-time pacing the wall-clock delay the
  // receiver applies. nullptr: ideal, kept one step; and for a relay, which
  // applies the delay itself.
  const NetworkLinkConfig* link = nullptr;
};

// Where its output goes.
struct OutputPort {
  std::int32_t consumer = 0;         // whose reader must have matched before the first write
  bool read_by_orchestrator = true;  // the orchestrator records it
};

// A component's ports in `scenario`: from the producer, or from the relay
// that carries the link; to the consumer, or to the relay.
InputPort input_port(std::int32_t role, const Scenario& scenario);
OutputPort output_port(std::int32_t role, const Scenario& scenario);
// A relay's: from the producer, to the consumer, on the delivered topic.
InputPort relay_input_port(std::int32_t relay);
OutputPort relay_output_port(std::int32_t relay);

// A role's port on a connection beside the lockstep (the road preview):
// it publishes or reads `topic`, whose other end is `peer`, by identity. In
// real-time pacing a reader delays what it takes by its lockstep input's
// wall-clock model, as it delays its input samples.
struct AheadPort {
  const char* topic = "";
  std::int32_t peer = 0;
  bool publishes = false, reads = false;
  std::int64_t horizon_steps = 0;  // acting on step k needs the samples through k + horizon_steps
};
// The one the scenario uses for `role`, if any (a role has at most one).
std::optional<AheadPort> ahead_port(std::int32_t role, const Scenario& scenario);

// Who takes part in a run of `scenario`: every producer and consumer, and
// the relays of the connections it relays.
std::vector<std::int32_t> run_roles(const Scenario& scenario);

}  // namespace qcar::dds
