#include "orchestrator/live_stream.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "common/run_graph.hpp"
#include "dds/config.hpp"
#include "dds/entities.hpp"
#include "dds/roles.hpp"

namespace qcar::orchestrator {

namespace {

constexpr std::size_t kMaxBucketsPerSample = 256;  // LiveRows.buckets' bound
constexpr int kLatencyBins = 32;                   // LiveLink.counts' bound
constexpr std::size_t kMaxLinks = 4;               // LiveRows.links' bound

void widen(double& low, double& high, double v) {
  low = std::min(low, v);
  high = std::max(high, v);
}

}  // namespace

LiveStream::LiveStream(const Scenario& scenario, DdsTransport& transport)
    : transport_(transport),
      age_(scenario, delay_),
      step_ns_(scenario.run.step_ns),
      // Whole steps, so that a bucket's rows do not depend on rounding.
      bucket_ns_(std::max<std::int64_t>(1, (scenario.run.steps() + 1 + kMaxBuckets - 1) / kMaxBuckets) *
                 scenario.run.step_ns),
      modelled_delay_s_(to_seconds(scenario.controller.model_delay_ns)) {
  // Four bins a decade from 1 us: up to about 56 s.
  for (int i = 0; i <= kLatencyBins; ++i) {
    latency_edges_us_.push_back(std::pow(10.0, i / 4.0));
    latency_edges_ns_.push_back(latency_edges_us_.back() * 1e3);
  }
  writer_ = transport.partition().optional_writer(
      &qcar_LiveRows_desc, dds::kLiveTopic, dds::nonblocking_lockstep_qos().get(), [](const char* why) {
        std::fprintf(stderr,
                     "qcar: warning: cannot publish qcar_live (%s), so no live view will show this run; in secure "
                     "mode, run deploy/security/make-pki.sh DIR again to add it to the permissions\n",
                     why);
      });
}

void LiveStream::on_row(const StepRecord& row, std::int64_t rows) {
  age_.on_row(row, rows);
  const SensorSample& sensor = row.sensor();
  const std::int64_t index = sensor.time_ns / bucket_ns_;
  const double body = sensor.state[1], susp = sensor.state[1] - sensor.state[0];
  const double command = row.command().force_N, applied = row.applied().force_N;
  const double delay = age_.last_age_steps() >= 0 ? to_seconds(age_.last_age_steps() * step_ns_) : -1.0;
  if (buckets_.empty() || buckets_.back().index != index) {
    qcar_LiveBucket b{};
    b.index = index;
    b.body_min = b.body_max = body;
    b.susp_min = b.susp_max = susp;
    b.command_min = b.command_max = command;
    b.applied_min = b.applied_max = applied;
    b.delay_min = b.delay_max = delay;
    buckets_.push_back(b);
  }
  qcar_LiveBucket& b = buckets_.back();
  ++b.rows;
  widen(b.body_min, b.body_max, body);
  widen(b.susp_min, b.susp_max, susp);
  widen(b.command_min, b.command_max, command);
  widen(b.applied_min, b.applied_max, applied);
  if (delay >= 0) {
    b.delay_min = b.delay_min < 0 ? delay : std::min(b.delay_min, delay);
    b.delay_max = std::max(b.delay_max, delay);
  }
  if (rows % 16 != 1 || writer_ <= 0) return;  // the clock is read every 16 rows
  const std::int64_t now = dds::wall_clock_ns();
  if (now < next_publish_ns_) return;
  next_publish_ns_ = now + kPeriodNs;
  publish();
}

void LiveStream::finish() {
  if (writer_ <= 0) return;
  // Everything, the last bucket complete now, in samples of at most
  // kMaxBucketsPerSample buckets. The run is over, so a full history may
  // be waited on now, briefly: a viewer that does not acknowledge within
  // kFinishNs misses the end.
  const std::int64_t deadline = dds::wall_clock_ns() + kFinishNs;
  while (dds::wall_clock_ns() < deadline) {
    const std::int64_t dropped = samples_dropped_;
    if (publish()) break;
    if (readers_ < 1) break;
    if (samples_dropped_ > dropped) dds_wait_for_acks(writer_, DDS_MSECS(100));
  }
}

bool LiveStream::publish() {
  const std::int32_t readers = dds::publication_matched(writer_);
  if (readers < 1) {
    readers_ = 0;
    return false;  // nobody watches: nothing is sent
  }
  if (readers > readers_) sent_ = 0;  // a new viewer gets every bucket from the first
  readers_ = readers;
  if (buckets_.empty()) return true;
  // The last bucket may still grow: it is sent again until it is final.
  const std::size_t first = std::min(sent_, buckets_.size() - 1);
  const std::size_t count = std::min(buckets_.size() - first, kMaxBucketsPerSample);

  qcar_LiveRows live{};
  live.run_id = transport_.run_id();
  live.seq_no = ++seq_;
  live.send_time_ns = dds::wall_clock_ns();
  live.bucket_ns = bucket_ns_;
  live.modelled_delay_s = modelled_delay_s_;
  live.buckets._buffer = buckets_.data() + first;
  live.buckets._length = live.buckets._maximum = static_cast<std::uint32_t>(count);
  live.latency_edges_us._buffer = latency_edges_us_.data();
  live.latency_edges_us._length = live.latency_edges_us._maximum = static_cast<std::uint32_t>(latency_edges_us_.size());
  const std::vector<LatencyHistogram>& latencies = transport_.link_latencies();
  std::vector<qcar_LiveLink> links;
  std::vector<std::vector<std::int64_t>> counts;
  for (std::size_t i = 0; i < latencies.size() && counts.size() < kMaxLinks; ++i) {
    counts.push_back(latencies[i].counts_between(latency_edges_ns_));  // kLatencyBins of them
  }
  for (std::size_t i = 0; i < counts.size(); ++i) {
    qcar_LiveLink link{};
    std::snprintf(link.name, sizeof link.name, "%s", graph::connections()[i].name);
    link.counts._buffer = counts[i].data();
    link.counts._length = link.counts._maximum = static_cast<std::uint32_t>(counts[i].size());
    links.push_back(link);
  }
  live.links._buffer = links.data();
  live.links._length = live.links._maximum = static_cast<std::uint32_t>(links.size());
  // A viewer that cannot keep up loses samples, never the run's time (a
  // write that would block fails at once); what it lost is sent again.
  if (dds_write(writer_, &live) < 0) {
    ++samples_dropped_;
    return false;
  }
  dds_write_flush(writer_);
  ++samples_sent_;
  sent_ = first + count;
  const bool newest = sent_ == buckets_.size();
  if (newest) --sent_;  // it may grow
  return newest;
}

}  // namespace qcar::orchestrator
