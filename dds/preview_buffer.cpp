#include "dds/preview_buffer.hpp"

#include <string>

#include "common/errors.hpp"

namespace qcar::dds {

bool PreviewBuffer::ready_for(std::int64_t grant_step) const {
  if (realtime_) return true;  // the wall clock waits for nothing: what has arrived is used
  for (std::int64_t j = handed_on_through_ + 1; j <= grant_step + horizon_steps_; ++j)
    if (samples_.count(j) == 0) return false;
  return true;
}

void PreviewBuffer::hand_on(std::int64_t grant_step, std::int64_t now_ns,
                            const std::function<void(const RoadPreviewSample&)>& to) {
  const std::int64_t through = grant_step + horizon_steps_;
  if (realtime_) {  // those that have arrived by now
    samples_.erase(samples_.begin(), samples_.lower_bound(grant_step));  // too late for their step
    for (auto it = samples_.begin(); it != samples_.end() && it->first <= through;) {
      if (it->second.available_ns > now_ns) {
        ++it;
        continue;
      }
      to(it->second.sample);
      it = samples_.erase(it);
    }
    return;
  }
  for (; handed_on_through_ < through; ++handed_on_through_) {
    const auto it = samples_.find(handed_on_through_ + 1);
    if (it == samples_.end())  // ready_for() waited for them: a broken invariant, not bad input
      throw ProtocolError("the road preview for step " + std::to_string(handed_on_through_ + 1) +
                          " is missing at step " + std::to_string(grant_step));
    to(it->second.sample);
    samples_.erase(it);
  }
}

}  // namespace qcar::dds
