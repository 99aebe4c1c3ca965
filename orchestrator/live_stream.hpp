// The live view's data (topic qcar_live, idl/qcar.idl): the run's rows
// decimated by simulated time into at most kMaxBuckets buckets, each with
// the least and greatest value of its rows, and each link's latency so far.
// At most 20 samples a second, and none while no reader matches: a run
// nobody watches pays a clock read every 16 rows and the bucket upkeep.
#pragma once

#include <cstdint>
#include <vector>

#include "common/scenario.hpp"
#include "engine/lockstep.hpp"
#include "orchestrator/dds_transport.hpp"
#include "qcar.h"

namespace qcar::orchestrator {

class LiveStream final : public LockstepObserver {
 public:
  static constexpr std::int64_t kMaxBuckets = 2000;         // a plot's width in points
  static constexpr std::int64_t kPeriodNs = 50'000'000;     // 20 samples a second at most (a page redraws at 10)
  static constexpr std::int64_t kFinishNs = 2'000'000'000;  // finish(): the end, waited on at most this long

  LiveStream(const Scenario& scenario, DdsTransport& transport);
  void on_row(const StepRecord& row, std::int64_t rows) override;
  // The run is over: what is left goes now (a viewer shows the end).
  void finish();
  std::int64_t samples_sent() const { return samples_sent_; }
  std::int64_t samples_dropped() const { return samples_dropped_; }

 private:
  // One sample of what the readers matched now have not had; whether it
  // held the newest bucket. A write that would block is dropped and counted.
  bool publish();

  DdsTransport& transport_;
  EffectiveDelay delay_;
  EffectiveDelayObserver age_;
  std::int64_t step_ns_;
  std::int64_t bucket_ns_;
  double modelled_delay_s_;
  std::vector<double> latency_edges_us_, latency_edges_ns_;  // the same edges, as sent and as binned
  dds_entity_t writer_ = -1;                                 // -1: refused by the permissions (a secure run's old PKI)
  std::vector<qcar_LiveBucket> buckets_;
  // buckets_[0, sent_) have gone, final, to the readers matched now.
  std::size_t sent_ = 0;
  std::int32_t readers_ = 0;  // matched at the last publication
  std::int64_t next_publish_ns_ = 0;
  std::uint64_t seq_ = 0;
  std::int64_t samples_sent_ = 0, samples_dropped_ = 0;
};

}  // namespace qcar::orchestrator
