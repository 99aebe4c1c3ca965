// Writes a writer's history could not take yet, kept in order. A component
// writes in Cyclone's receive thread, which must stay free to take the
// acknowledgements a blocked writer waits for: its writers do not block
// (dds_write returns DDS_RETCODE_TIMEOUT at once), and such a write is
// parked here and retried from the node's own thread.
#pragma once

#include <dds/dds.h>

#include <cstdint>
#include <deque>
#include <functional>

namespace qcar::dds {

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

}  // namespace qcar::dds
