// Records a run: streams rows to DIR/timeseries.csv (every run.record_every
// row, values round-trip exact with %.17g), accumulates the metrics over
// every row whatever is written, and writes DIR/summary.json atomically
// (temp file + rename), also for runs that ended in an error.
//
// DIR is the run's for its lifetime (results/output_dir.hpp). Before
// the first row, summary.json says "complete": false ("not finished"), so
// whatever ends the process, even SIGKILL, no file claims a complete run
// and summary.json always belongs to the timeseries beside it. A write that
// fails (disk full) ends the run at once with the system's reason.
#pragma once

#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "common/rejected_samples.hpp"
#include "common/scenario.hpp"
#include "results/comfort.hpp"
#include "engine/lockstep.hpp"
#include "results/output_dir.hpp"
#include "analysis/stability.hpp"
#include "plant/quarter_car.hpp"

namespace qcar {

inline constexpr const char* kTimeseriesHeader =
    "t,road_disp,wheel_disp,body_disp,wheel_vel,body_vel,force_cmd,force_applied,body_acc,susp_travel,tire_load";

struct RunMetrics {
  std::int64_t rows = 0;
  double rms_body_acc = 0;      // m/s^2
  double rms_body_acc_wk = 0;   // m/s^2, ISO 2631-1 Wk-weighted
  double peak_body_disp = 0;    // m, max |x2|
  double peak_susp_travel = 0;  // m, max |x2 - x1|
  double rms_tire_load = 0;     // N, dynamic tire load
};

struct LatencyStats {
  std::int64_t count = 0;
  double median_us = 0, p99_us = 0, max_us = 0;
};

// Latencies of a run of any length in fixed memory: logarithmic bins 0.5 %
// wide, so the median and p99 are within 0.5 %; count and max are exact.
// Latencies below 1 ns (clock skew between hosts) count in the first bin.
class LatencyHistogram {
 public:
  LatencyHistogram();
  void add(std::int64_t ns);
  LatencyStats stats() const;
  // How many samples fell in each [edges_ns[i], edges_ns[i + 1]), by bin
  // centre: edges_ns.size() - 1 counts. The first also holds what lies
  // below the first edge, the last what lies at or above the last edge.
  std::vector<std::int64_t> counts_between(const std::vector<double>& edges_ns) const;

 private:
  std::vector<std::int64_t> bins_;
  std::int64_t count_ = 0, max_ns_ = 0, min_ns_ = 0;
};

struct ParticipantInfo {
  std::string role, host, guid;
  std::int64_t pid = 0;
  std::string exit_message;  // what it said when it left, in words (its counts, or its own message)
  // What it counted over the run (dds/exit_counts.hpp): "counts" in summary.json.
  std::vector<std::pair<std::string, std::int64_t>> counts;
  RejectedSamples rejected;  // as of its last status
  // The topic its outputs were recorded from: its records topic when it
  // sent them in batches, else its output topic (empty: a relay).
  std::string recorded_from;
  // Seconds after the orchestrator joined the domain: its first status
  // (it had the run configuration), and its READY (its peers had matched);
  // -1: never seen. Where a slow start-up went, participant by participant.
  double joined_s = -1, ready_s = -1;
};

// Wall-clock facts of a distributed run; kept in their own sections of
// summary.json ("participants", "transport") so the rest stays deterministic.
struct DistributedReport {
  std::string run_name;
  std::uint64_t run_id = 0;
  std::vector<ParticipantInfo> participants;
  std::vector<std::pair<std::string, LatencyStats>> link_latency;  // link name, stats
  double wall_time_s = 0;
  double wall_time_per_step_us = 0;
  // From joining the DDS domain to the run's start: discovery, the
  // participants' start-up, and at least the name-clash listening time.
  double start_up_s = 0;
  // From the END grants to every participant's last status (-1: the run
  // did not get that far).
  double teardown_s = -1;
  // Lockstep: the plant's wall-clock time from one sensor sample to the
  // next, per step (the orchestrator sees its outputs in bursts).
  LatencyStats step_time;
  bool realtime = false;
  // run.block resolved: the steps per block sample, 1 for none (which
  // producers sent blocks is in their counts, block_steps).
  std::int64_t block = 1;
  std::int64_t overruns = 0;  // real time: phases released more than a quarter step late
  RejectedSamples rejected;   // by the orchestrator's own readers
  // Lockstep: waits for an output that outlasted 5 ms and so flushed the
  // grant writers (a grant's retransmission waits in Cyclone's write batch).
  std::int64_t long_waits = 0;
  // The live view's samples (topic qcar_live): sent, and lost to a viewer
  // that could not keep up (sent again later).
  std::int64_t live_samples = 0, live_samples_dropped = 0;
};

struct RunSummary {
  bool complete = false;
  std::string error;  // empty when complete
  int signal = 0;     // the terminating signal that stopped the run, or 0
  LockstepOutcome outcome;
  RunMetrics metrics;
  StabilityReport stability;
  std::optional<DistributedReport> distributed;
};

// Watches the loop (LockstepObserver): each row is recorded.
class RunRecorder final : public LockstepObserver {
 public:
  // Takes DIR (InputError when another run holds it) and marks it as
  // holding an unfinished run; OutputError when that cannot be written.
  RunRecorder(const Scenario& scenario, const std::string& out_dir);
  ~RunRecorder() override;
  RunRecorder(const RunRecorder&) = delete;
  RunRecorder& operator=(const RunRecorder&) = delete;

  // OutputError when the row cannot be written.
  void record(const StepRecord& row);
  void on_row(const StepRecord& row, std::int64_t) override { record(row); }
  RunMetrics metrics() const;
  // Flushes the timeseries and writes summary.json. A timeseries that could
  // not be completed makes `summary` incomplete, with the reason. Throws
  // OutputError when summary.json cannot be written (the one on disk then
  // still says the run did not finish).
  void finish(RunSummary& summary);


 private:
  struct FileCloser {
    void operator()(std::FILE* f) const { std::fclose(f); }
  };
  const Scenario& scenario_;
  QuarterCarModel model_;
  std::string out_dir_;
  OutputDirectory directory_;
  std::string write_error_;  // the first failed write of the timeseries
  std::unique_ptr<std::FILE, FileCloser> timeseries_;
  WkWeightedRms comfort_;
  std::int64_t rows_ = 0;
  double sum_sq_body_acc_ = 0, sum_sq_tire_load_ = 0;
  double peak_body_disp_ = 0, peak_susp_travel_ = 0;
};

std::string summary_json(const Scenario& scenario, const RunSummary& summary);

}  // namespace qcar
