// The generic node's flow, without wire types: which grant it acts on
// next (GrantCursors), writes that must wait for room (ParkedWrites), and
// when buffered records leave (records_due). Type-free: the node asks
// whether an input has arrived and does the work.
#pragma once

#include <dds/dds.h>

#include <cstdint>
#include <deque>
#include <functional>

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

}  // namespace qcar::dds
