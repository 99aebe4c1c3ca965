// The orchestrator's side of the lockstep protocol (docs/protocol.md).
// Its readers, grants and checks all come from the run's graph
// (common/run_graph.cpp). Lockstep: schedule() grants every stage of a step
// before the step runs; each role acts once its grant and its input sample
// are both there, so the samples go plant -> controller -> actuator ->
// plant directly and the orchestrator collects the outputs, off the
// critical path. Real-time pacing: each stage becomes a grant released on
// the wall clock. A grant names the input sample's step (the delivery
// schedule); receivers only buffer by step.
//
// Every wait is bounded. A wait ends early, with RunAborted naming the role
// and the step, when a participant reports STATE_ERROR, when its writer
// unmatches (it died or left), or when `on_wake` throws (the launcher's
// check of its child processes); with Interrupted on SIGINT/SIGTERM. The
// run's membership (configuration, statuses, start-up, report) is in
// run_roster.cpp.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <memory_resource>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "common/errors.hpp"
#include "common/scenario.hpp"
#include "dds/entities.hpp"
#include "dds/identity.hpp"
#include "dds/node_options.hpp"
#include "engine/lockstep.hpp"
#include "qcar.h"
#include "results/recorder.hpp"

namespace qcar::orchestrator {

// The DDS options every process of the run shares, and the orchestrator's own.
struct DistributedOptions : dds::DdsOptions {
  std::string run_name;
  // A name qcar made up (its pid and 32 random bits): no other orchestrator
  // holds it, so the run need not listen for one (kNameClashListenNs).
  bool run_name_is_fresh = false;
  double discovery_timeout_s = 10;
  double step_timeout_s = 10;
};

// Values by step whose nodes come from a pool (DdsTransport::step_nodes_).
template <typename T>
using StepMap = std::pmr::map<std::int64_t, T>;

class DdsTransport final : public LockstepTransport {
 public:
  DdsTransport(const Scenario& scenario, const DistributedOptions& options, std::function<void()> on_wake);
  ~DdsTransport() override;

  // Publishes the run configuration (transient-local) for participants to pick up.
  void publish_config();
  // Waits until plant, controller and actuator (and the qcar-link relays
  // when the scenario uses them) are READY and matched.
  void await_participants();

  // Waits for the stage's output (lockstep: granted ahead by schedule();
  // real time: grants the stage when it is due first). The participants
  // hold their own copies of every input sample; their grants name which
  // one (the schedule), so no sample is sent here.
  StageSample act(std::size_t stage, const StepSchedule& step) override;
  // Lockstep: grants the step's actions at once, ahead of it.
  void schedule(const StepSchedule& schedule) override;

  // Takes the run configuration out of the domain once the run is over, so
  // that a slow teardown does not hold the run name.
  void withdraw_config();
  // After a failed run: ends it for every participant still there, at once
  // (an ACTION_END with kAbortedRunInputStep; publish the FAILED progress,
  // which carries the reason, first).
  void abort_run();
  // Grants ACTION_END to every role and waits (bounded) for their EXITING.
  void finish();

  // qcar watch's view of the run (topic qcar_progress; nobody in the
  // lockstep reads it). last: the last recorded row, if any.
  void publish_progress(std::int32_t state, std::int64_t rows, const StepRecord* last, const RunMetrics& metrics,
                        const std::string& message);

  // rows: how many rows the run completed, for the wall time per step.
  DistributedReport report(std::int64_t rows) const;
  dds_entity_t guard() const { return guard_; }
  std::uint64_t run_id() const { return run_id_; }
  // The live view's (live_stream.hpp): where to publish, and each
  // connection's input latencies so far.
  dds::RunPartition& partition() { return partition_; }
  const std::vector<LatencyHistogram>& link_latencies() const { return link_ns_; }

 private:
  struct Status {
    std::int32_t state = 0;
    std::int64_t at_step = -1;
    std::string message;
    ParticipantInfo info;
    std::int64_t heard_ns = 0, ready_ns = 0;  // its first status, its first READY (wall clock)
  };

  void flush_grants();
  // A wait for an output longer than this flushes the grant writers (see wait_until()).
  static constexpr dds_duration_t kFlushAfter = DDS_MSECS(5);
  std::int64_t long_waits_ = 0;  // waits that lasted past kFlushAfter (summary.json: waits_over_5ms)
  dds_duration_t collect_interval() const;
  void grant(std::int32_t role, std::int32_t action, std::int64_t step, std::int64_t input_step);
  // Takes what has arrived on every reader, then checks: another
  // orchestrator under our run name, participants' errors, lost ones
  // (throws RunAborted for any of them).
  void collect_and_check();
  void take_statuses();
  void check_statuses();  // RunAborted for a participant's error, or one that left
  // "the <role> reported an error at step N: <its message>"
  static RunAborted participant_error(std::int32_t role, const Status& st);
  bool last_words_from(std::int32_t role);
  // A producer whose writer has gone: RunAborted with its error, once the
  // rows reach its step or kErrorGraceNs passes; lost otherwise.
  void check_producer_gone(std::int32_t role);
  static constexpr std::int64_t kErrorGraceNs = 1'000'000'000;
  std::map<std::int32_t, std::int64_t> error_grace_until_;  // by role: see check_producer_gone()
  // Another orchestrator under our run name (docs/protocol.md, "Run names"):
  // before the run starts, the later of the two refuses (RunAborted).
  void check_name_clash();
  // The run starts no sooner than this after our participant joined the
  // domain, so that an orchestrator already holding the name is heard
  // first even when our participants are ready at once (discovery of a
  // running peer takes 5-18 ms here). A spawned run's participants take
  // about 0.1 s to be ready.
  static constexpr std::int64_t kNameClashListenNs = 300'000'000;
  std::int64_t joined_domain_ns_ = 0;
  std::int64_t may_start_ns_ = 0;  // when await_participants() let the run start
  // Whether an output sample may be recorded (else counted in rejected_);
  // RunAborted when it holds a non-finite value.
  template <typename Wire, typename Sample>
  bool admit(const Wire& s, const StepMap<Sample>& received, std::int32_t producer);
  // A producer's outputs: from its records samples once it records in
  // batches (records_from_), else from its output topic's `reader`.
  template <typename Wire, typename Record>
  void take_outputs(std::int32_t producer, dds_entity_t reader, const Record& record);
  // A lockstep connection's outputs, as the orchestrator collects them.
  struct Collected {
    explicit Collected(std::pmr::memory_resource* nodes) : received(nodes) {}
    std::int32_t producer = 0;
    const graph::Connection* connection = nullptr;
    dds_entity_t reader = -1;  // on its output topic
    StepMap<StageSample> received;
    // The stage whose grant named the input an output carries (-1: none),
    // and whether that is the step before's (the plant's sample carries
    // the applied force of the advance before it).
    int input_stage = -1;
    bool input_of_step_before = false;
    int input_connection = -1;  // the producer's input, whose latency an output reports
    bool opens_row = false;     // stage 0's: the step time is measured on it
    std::string what;           // "the plant's sensor sample", for the wait's error
  };
  std::size_t last_row_stage_ = 0;  // the row is complete once its output is in
  template <typename Wire>
  void record_output(Collected& c, const Wire& s);
  Collected& collected_from(int connection);
  // The reader that tells whether a producer is still there.
  dds_entity_t producer_reader(std::int32_t producer, dds_entity_t output_reader) const;
  // Lockstep: ProtocolError unless an output's input_step is what its grant
  // named (the plant's: the advance before it), so that the effective
  // delay in summary.json can be trusted (docs/protocol.md).
  void check_input_step(const Collected& c, std::int64_t step, std::int64_t input_step);
  // Whether `writer` belongs to the producer's participant (counted as unexpected if not).
  bool from_producer(dds_entity_t reader, dds_instance_handle_t writer, std::int32_t producer);
  // Waits until done(), failing after timeout_s. wake_at (wall clock ns, 0:
  // none) also ends each blocking wait, for conditions that are about time.
  void wait_for(const std::function<bool()>& done, double timeout_s, const std::string& what,
                std::int64_t wake_at = 0);
  // The same with an absolute deadline (wall clock ns); timeout_s is what
  // the error message reports.
  void wait_until(const std::function<bool()>& done, std::int64_t deadline, double timeout_s,
                  const std::string& what, std::int64_t wake_at);
  // Real-time pacing: waits until stage `stage` of the current step is due
  // on the wall clock, then grants its action (sent at once).
  void release(std::size_t stage, std::int64_t input_step);
  // Waits for the current step's output in `received` and takes it.
  StageSample await_output(StepMap<StageSample>& received, const std::string& what);

  // The nodes of the maps by step (received outputs, granted inputs),
  // recycled: a malloc and a free per step and map were a tenth of the
  // orchestrator's time. Declared first, so it outlives the maps.
  std::pmr::unsynchronized_pool_resource step_nodes_;
  const Scenario& scenario_;
  DistributedOptions options_;
  std::function<void()> on_wake_;
  std::vector<std::int32_t> roles_;
  // Steps of grants flushed at once: half the lookahead, so the
  // participants hold at least another half when a batch leaves.
  std::int64_t grant_batch_;
  std::uint64_t run_id_;
  dds::RunPartition partition_;
  dds::Waiter waiter_;
  dds_entity_t guard_;
  dds_entity_t config_writer_, config_reader_, status_reader_, progress_writer_;
  std::int64_t config_first_published_ns_ = 0;  // RunConfig.send_time_ns: decides a name clash
  std::set<std::uint64_t> other_runs_;          // run ids of the later orchestrators seen under our name
  std::uint64_t progress_seq_ = 0;
  std::int64_t progress_start_ns_ = 0;
  std::map<std::int32_t, dds_entity_t> grant_writers_;
  // Grants in blocks: a role's StepGrants writer (with run.block > 1), and
  // for each role that reads them the grants until the next flush_grants().
  std::map<std::int32_t, dds_entity_t> grant_blocks_writers_;
  std::map<std::int32_t, std::vector<qcar_StepGrant>> pending_grants_;
  std::uint64_t grant_blocks_seq_ = 0;
  std::vector<Collected> collected_;
  // Records in batches (docs/protocol.md): each producer's records reader
  // (-1: refused by the permissions), and those producers whose output
  // writer asked to be recorded from it (their output reader is deleted).
  std::map<std::int32_t, dds_entity_t> records_readers_;
  std::map<std::int32_t, bool> records_from_;
  // Lockstep: the input step each stage's grant named, by stage and step.
  std::vector<StepMap<std::int64_t>> granted_input_;
  bool running_ = false;  // participants are READY; losing one is now an error
  bool finishing_ = false;
  std::int64_t current_step_ = -1;
  std::int64_t granted_through_ = -1;  // the plant's last granted SAMPLE: outputs up to it may come
  std::int64_t unflushed_steps_ = 0;
  bool collecting_ = false;  // lockstep, running: outputs are polled, not waited on
  dds_time_t next_wake_check_ = 0;
  std::uint64_t grant_seq_ = 0;
  std::map<std::int32_t, Status> statuses_;
  // abort_run(): how long the survivors get to say their last status.
  static constexpr dds_duration_t kSurvivorsLastWordsNs = DDS_SECS(2);
  std::set<std::string> late_duplicates_;  // GUIDs of a role's second participant, heard once the run ran
  std::vector<LatencyHistogram> link_ns_;  // by connection
  LatencyHistogram step_time_ns_;
  std::int64_t last_opening_step_ = -1, last_opening_send_ns_ = 0;
  std::int64_t started_ns_ = 0, finished_ns_ = 0, last_row_ns_ = 0;
  std::int64_t exited_ns_ = 0;  // every participant's last status after the END
  std::int64_t overruns_ = 0;  // real time: phases released late by more than a quarter step
  RejectedSamples rejected_;
  dds::WriterVerdicts producer_writers_;  // from_producer()'s answers
};

}  // namespace qcar::orchestrator
