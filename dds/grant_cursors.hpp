// The grants a component holds, and where it is in them (docs/protocol.md,
// "Pipelining"). A role that is not pipelined takes them in order, one at a
// time. A pipelined one (lead L > 0) moves two cursors over them:
//   - consumption: each grant's input is consumed as it arrives, in grant
//     order (consumed_through());
//   - publication: grant k's output is published once the inputs through
//     k - L are consumed (published_through()), usually before its own.
// Type-free: the node asks whether an input has arrived and does the work.
#pragma once

#include <cstdint>
#include <deque>

#include "qcar.h"

namespace qcar::dds {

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

}  // namespace qcar::dds
