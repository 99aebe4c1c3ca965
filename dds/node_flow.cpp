#include "dds/node_flow.hpp"

#include <algorithm>

#include "dds/entities.hpp"

namespace qcar::dds {

void GrantCursors::add(const qcar_StepGrant& grant) {
  grants_.push_back(grant);
  if (grant.action != qcar_ACTION_END) granted_through_ = std::max(granted_through_, grant.grant_step);
}

const qcar_StepGrant* GrantCursors::held(std::int64_t step) const {
  const std::int64_t index = step - first_held_step_;
  if (index < 0 || index >= static_cast<std::int64_t>(grants_.size())) return nullptr;
  const qcar_StepGrant& g = grants_[static_cast<std::size_t>(index)];
  return g.action == qcar_ACTION_END ? nullptr : &g;
}

// By position: a grant out of order (or after a gap) is still offered for
// the step it stands at, and the node's check of its step reports it.
const qcar_StepGrant* GrantCursors::next_to_consume() const { return held(consumed_through_ + 1); }

const qcar_StepGrant* GrantCursors::next_to_publish() const {
  const qcar_StepGrant* g = held(published_through_ + 1);
  return g != nullptr && g->grant_step - lead_ <= consumed_through_ ? g : nullptr;
}

void GrantCursors::published(std::int64_t step) {
  published_through_ = step;
  if (consumed_through_ < step) ++published_ahead_;
}

bool GrantCursors::drop_done_and_reach_end() {
  while (!grants_.empty() && grants_.front().action != qcar_ACTION_END &&
         grants_.front().grant_step <= std::min(consumed_through_, published_through_))
    pop_front();
  return !grants_.empty() && grants_.front().action == qcar_ACTION_END;
}

bool GrantCursors::holds_grant_after(std::int64_t step) const {
  return std::any_of(grants_.begin(), grants_.end(),
                     [&](const qcar_StepGrant& g) { return g.action != qcar_ACTION_END && g.grant_step > step; });
}

void ParkedWrites::write_or_park(Write write) {
  const dds_return_t rc = queue_.empty() ? write() : DDS_RETCODE_TIMEOUT;
  if (rc == DDS_RETCODE_TIMEOUT) {
    queue_.push_back(std::move(write));
    ++parked_;
  } else {
    check(rc, "dds_write");
  }
}

bool ParkedWrites::retry() {
  while (!queue_.empty()) {
    const dds_return_t rc = queue_.front()();
    if (rc == DDS_RETCODE_TIMEOUT) return false;
    check(rc, "dds_write");
    queue_.pop_front();
  }
  return true;
}

bool records_due(std::int64_t oldest_buffered, std::int64_t granted_through, std::int64_t lookahead_steps,
                 std::int64_t last_step) {
  return oldest_buffered + (lookahead_steps + 1) / 2 <= granted_through || granted_through >= last_step;
}

}  // namespace qcar::dds
