// The generic node without wire types (dds/component_node.hpp adds them):
// which grant it acts on next (GrantCursors), writes that must wait for
// room (ParkedWrites), when buffered records leave (records_due), and the
// node itself, GrantServer: its ports and their match check, the grants'
// checks, the wall-clock link model, the road-preview port, and how it
// serves. The steps are taken in Cyclone's receive thread, in the
// data-available listeners of its readers, so that each hop of a step costs
// one thread hand-off fewer. The node's own thread only watches signals,
// the orchestrator leaving and the grant timeout, finishes what a listener
// cannot do there (re-checking matches, a write that has to wait), and
// reports what the listeners ended with.
#pragma once

#include <dds/dds.h>

#include <cstdint>
#include <deque>
#include <exception>
#include <functional>
#include <optional>
#include <vector>

#include "common/network_link.hpp"
#include "common/run_graph.hpp"
#include "dds/connections.hpp"
#include "dds/identity.hpp"
#include "dds/participant.hpp"
#include "dds/preview_buffer.hpp"
#include "qcar.h"

namespace qcar::dds {

// The grants a component holds, and where it is in them (docs/protocol.md,
// "Pipelining"). A role that is not pipelined takes them in order, one at a
// time. A pipelined one (lead L > 0) moves two cursors over them:
//   - consumption: each grant's input is consumed as it arrives, in grant
//     order (consumed_through());
//   - publication: grant k's output is published once the inputs through
//     k - L are consumed (published_through()), usually before its own.
class GrantCursors {
 public:
  // lead 0: not pipelined.
  void set_lead(std::int64_t lead) { lead_ = lead; }
  std::int64_t lead() const { return lead_; }

  void add(const qcar_StepGrant& grant);
  // The last step granted (-1: none yet), END aside.
  std::int64_t granted_through() const { return granted_through_; }
  bool empty() const { return grants_.empty(); }

  // Not pipelined: the next grant, and done with it.
  const qcar_StepGrant& front() const { return grants_.front(); }
  void pop_front() {
    grants_.pop_front();
    ++first_held_step_;
  }

  // Pipelined: the grant whose input is to be consumed next, or nullptr (none
  // held, or only the END).
  const qcar_StepGrant* next_to_consume() const;
  void consumed(std::int64_t step) { consumed_through_ = step; }
  // The grant whose output may be published now, or nullptr: the next one
  // after the last published, once the inputs through its step - lead are in.
  const qcar_StepGrant* next_to_publish() const;
  // Counts it as published ahead when its own input is not consumed yet.
  void published(std::int64_t step);
  // Lets go of the grants both cursors have passed. Then true when the END
  // is next: every grant before it is done.
  bool drop_done_and_reach_end();

  std::int64_t consumed_through() const { return consumed_through_; }
  std::int64_t published_through() const { return published_through_; }
  std::int64_t published_ahead() const { return published_ahead_; }
  // Whether a grant after `step` (not the END) is held: more to publish.
  bool holds_grant_after(std::int64_t step) const;

 private:
  // The held grant at `step`'s position, or nullptr (the END is no step's).
  // The grants are held one per step, from first_held_step_ on, which is
  // min(consumed_through_, published_through_) + 1 once the done ones are let go.
  const qcar_StepGrant* held(std::int64_t step) const;

  std::deque<qcar_StepGrant> grants_;
  std::int64_t lead_ = 0;
  std::int64_t first_held_step_ = 0;
  std::int64_t granted_through_ = -1;
  std::int64_t consumed_through_ = -1, published_through_ = -1;
  std::int64_t published_ahead_ = 0;
};

// Writes a writer's history could not take yet, kept in order. A component
// writes in Cyclone's receive thread, which must stay free to take the
// acknowledgements a blocked writer waits for: its writers do not block
// (dds_write returns DDS_RETCODE_TIMEOUT at once), and such a write is
// parked here and retried from the node's own thread.
class ParkedWrites {
 public:
  // A write that owns what it writes: a parked one runs later.
  using Write = std::function<dds_return_t()>;

  // Writes now, or, behind the writes already waiting, parks it: samples
  // keep their order. DdsError for a write that fails otherwise.
  void write_or_park(Write write);
  // Retries the parked writes in order, up to the first the history still
  // cannot take; true when none is left waiting.
  bool retry();
  bool empty() const { return queue_.empty(); }
  // How many writes have had to wait, over the run.
  std::int64_t parked_count() const { return parked_; }

 private:
  std::deque<Write> queue_;
  std::int64_t parked_ = 0;
};

// Records in batches (docs/protocol.md, "Records in batches"), the hold
// rule: whether the outputs buffered from step `oldest_buffered` on must
// leave now. The orchestrator grants in halves of the lookahead L, so with
// grants through `granted_through` it waits at most for the rows through
// granted_through - ceil(L/2), or for the run's last step.
bool records_due(std::int64_t oldest_buffered, std::int64_t granted_through, std::int64_t lookahead_steps,
                 std::int64_t last_step);

// The node, whatever its wire types: a component's ports and the serving
// of its grants. ComponentNode<Input, Output> derives from it.
class GrantServer : public Participant {
 protected:
  GrantServer(std::int32_t role, const NodeOptions& options);

  // Until ACTION_END, or the failure a listener ended with.
  void serve() final;

  // In a listener, with state_mutex_ held: takes what has arrived and acts
  // on every grant that is ready; sets ended_ at ACTION_END.
  virtual void act_while_ready() = 0;
  // After act_while_ready(), and on the way out (state_mutex_ held).
  virtual void send_records_if_due() = 0;
  virtual void send_records_now() = 0;
  // From the node's thread, about every kBlockStallNs while it holds part
  // of a block (state_mutex_ held): sends a block that has not grown since
  // the last call.
  virtual void flush_stalled_block() = 0;
  // Whether part of a block waits to be sent (state_mutex_ held). Only then
  // does the node's thread wake every kBlockStallNs: a block usually leaves
  // whole from the listener, and a timer that ran regardless cost each node
  // a thousand wake-ups a second.
  virtual bool holds_block() const { return false; }
  static constexpr dds_duration_t kBlockStallNs = DDS_MSECS(1);

  // Writers write only once the readers of the protocol's participants have
  // matched them, by identity: our output reaches the consumer (and the
  // orchestrator, which records it), our status reaches the orchestrator,
  // and our input reader knows the producer's writer (a volatile reader
  // drops what a writer sent before the reader matched it). Any number of
  // other readers (an observer, a stranger) neither counts nor is needed
  // (docs/protocol.md, "Identity"). Returns the first match still missing,
  // in words ("qcar-actuator to read our qcar_command"); empty once all are.
  virtual std::string unmatched();
  // The readers whose data wake the listener.
  virtual std::vector<dds_entity_t> listened_readers() const;
  void await_matches() override;
  // Whether our outputs go in blocks (sends_blocks_), from the matches as
  // they are; with state_mutex_ held once the listeners run.
  void decide_blocks();

  // The first write checks the matches again: a stale reader (another
  // run's process in the partition) may have counted at READY and left.
  // false: serve() re-checks them (that needs the receive thread) and
  // calls the listener again. state_mutex_ held.
  bool may_write();

  // From the run configuration: the ports, the road-preview port and its
  // entities, the wall-clock link, and the lead the grants are taken with
  // (0: not pipelined).
  void prepare_ports(std::int64_t pipeline_lead);
  // Takes the grants that have arrived into cursors_.
  void take_grants();

  // When a received sample counts as arrived. In real-time pacing the
  // link's model (network.<link>.*) is applied here on the wall clock:
  // nullopt for a lost sample.
  std::optional<std::int64_t> arrival(std::int64_t now);
  // Whether a writer belongs to our producer's participant; kept per writer.
  // From the input topic, or from the producer's blocks (block_reader_).
  bool from_producer(dds_instance_handle_t writer);
  bool from_producer_blocks(dds_instance_handle_t writer);

  // Its role's stage that performs `action`; nullptr for one it does not perform.
  const graph::Stage* stage_for(std::int32_t action) const;
  bool consumes(std::int32_t action) const;
  // Grants come from the network: a wrong one is an error to report, not a
  // broken invariant of the component. `expected` is the step it must be for.
  void check_grant(const qcar_StepGrant& g, std::int64_t expected) const;

  // The road preview (controller.road = "preview"), our port beside the
  // lockstep: each step once, from its producer's writer alone.
  void drain_previews();
  // Written before grant g's output.
  void publish_previews(const std::vector<RoadPreviewSample>& previews);

  // Written now, or parked behind the writes already waiting.
  template <typename Wire>
  void write_or_park(dds_entity_t writer, const Wire& sample) {
    parked_.write_or_park([writer, sample] { return dds_write(writer, &sample); });
  }

  // Shared by the listeners and serve(), under state_mutex_.
  bool ended_ = false;
  dds_time_t last_activity_ = 0;
  ParkedWrites parked_;  // writes the histories could not take yet
  GrantCursors cursors_;  // the grants held, and how far we are in them

  std::vector<graph::Stage> stages_;  // its role's, from the run's graph
  InputPort input_;
  OutputPort output_port_;
  dds_entity_t input_reader_ = 0, output_writer_ = 0;
  dds_entity_t records_writer_ = 0;  // 0: the orchestrator reads the output topic
  // Blocks (docs/protocol.md, "Blocks"). As a consumer: the reader of the
  // producer's records topic, where a producer that can sends our inputs
  // in blocks (0: we read none). As a producer: whether our outputs reach
  // the consumer in blocks, decided as the ports match (unmatched()).
  dds_entity_t block_reader_ = 0;
  bool sends_blocks_ = false;
  std::int64_t grant_blocks_ = 0;                    // StepGrants samples taken
  std::vector<std::string> readers_without_blocks_;  // the participants that keep us from sending blocks
  bool ideal_links_ = true;
  AheadPort ahead_;
  PreviewBuffer previews_;

 private:
  static void on_data_available(dds_entity_t, void* arg);
  dds_duration_t grant_timeout() const;
  bool written_by(dds_entity_t reader, dds_instance_handle_t writer, std::int32_t role, WriterVerdicts& verdicts);

  bool recheck_matches_ = false, matches_rechecked_ = false;
  bool timing_block_ = false;  // the node's thread wakes every kBlockStallNs (holds_block())
  std::exception_ptr failure_;
  std::optional<NetworkLink> wall_link_;  // real-time pacing, applied here (not by a qcar-link)
  WriterVerdicts input_writers_;          // from_producer()'s answers
  WriterVerdicts block_writers_;          // from_producer_blocks()'s
  dds_entity_t preview_writer_ = 0, preview_reader_ = 0;
  uint64_t preview_seq_ = 0;
  WriterVerdicts preview_writers_;  // the preview's producer, as from_producer()
};

}  // namespace qcar::dds
