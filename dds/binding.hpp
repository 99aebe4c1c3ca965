// What a component declares to be served over DDS by the generic node
// (dds/component_node.hpp): its role and the wire types of its input and
// output (its topics, peers and actions are the run graph's,
// common/run_graph.cpp, read through dds/connections.hpp), its lead, and
// its step. A component's own folder holds its binding next to its main
// (plant/plant_node.cpp, ...). Each grant names the input it
// consumes, and the step may produce an output. A relay declares less
// (dds/relay_node.hpp).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "common/network_link.hpp"
#include "common/scenario.hpp"
#include "dds/connections.hpp"
#include "dds/exit_counts.hpp"
#include "dds/wire.hpp"
#include "qcar.h"

namespace qcar::dds {

template <typename InputWire, typename OutputWire>
class Binding {
 public:
  using Input = InputWire;
  using Output = OutputWire;
  virtual ~Binding() = default;

  // Its role; its topics, peers and actions are its rows in common/run_graph.cpp.
  virtual std::int32_t role() const = 0;
  // Builds the component from the run configuration (InputError: this role
  // cannot take part in such a run).
  virtual void prepare(const Scenario& scenario) = 0;
  // How many steps past its last consumed input its output is already
  // determined (the component's own lead_steps()). With run.schedule =
  // "dependencies" a binding that pipelines() is served in two cursors: the
  // node consumes each grant's input as it arrives (consume()) and publishes
  // grant k's output (output()) once the inputs of the grants through
  // k - lead are consumed, before grant k's own (docs/protocol.md,
  // "Pipelining"). The plant's lead of 1 needs none of this: its SAMPLE
  // grant has no input, so its grants already express it.
  virtual std::int64_t lead_steps() const { return 0; }
  virtual bool pipelines() const { return false; }
  // Pipelining: grant g's input, in grant order.
  virtual void consume(const qcar_StepGrant&, const Delivered<InputWire>&) {}
  // Pipelining: grant g's output; the inputs through g.grant_step - lead are consumed.
  virtual std::optional<OutputWire> output(const qcar_StepGrant&) { return std::nullopt; }

  // The actions it performs, and whether each consumes the input its grant
  // names, are its role's stages in the run's graph (common/run_graph.cpp).
  // The step its next grant must be for; by default the one after the last.
  virtual std::int64_t next_grant_step(std::int64_t last_grant_step) const { return last_grant_step + 1; }
  // One step: the output to publish, if the action has one. The node adds
  // run_id, seq_no and send_time_ns.
  virtual std::optional<OutputWire> act(const qcar_StepGrant& grant, const Delivered<InputWire>& input) = 0;

  // The road preview, a second port beside the lockstep (its row in
  // common/run_graph.cpp, when the scenario uses it; docs/protocol.md, "Road
  // preview"). Its publisher returns what to send before grant g's output,
  // up to step `through`; its reader is handed each sample, in step order,
  // before the step that needs it.
  virtual std::vector<RoadPreviewSample> previews_for(const qcar_StepGrant&, std::int64_t /*through*/) { return {}; }
  virtual void on_preview(const RoadPreviewSample&) {}
  // What the role counted, for its last status (dds/exit_counts.hpp).
  virtual ExitCounts exit_counts() const { return {}; }
};

}  // namespace qcar::dds
