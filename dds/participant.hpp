// What every process of a run shares (docs/protocol.md, "Participant life
// cycle"): the run configuration, the status reports, the grant topic of
// its role, the identities of its peers, and waits that are all bounded.
// The life cycle, run():
//   1. wait for the run configuration of run --run NAME (--config-timeout);
//   2. prepare() from it, report JOINED;
//   3. await_matches(): until its writers reach, and its reader hears, the
//      participants the protocol names; report READY;
//   4. serve() until ACTION_END; report EXITING.
// A failure is reported as STATE_ERROR. Exit codes: 0 done, 1 failure, 2 bad
// input, 128+signal when interrupted.
#pragma once

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "common/rejected_samples.hpp"
#include "common/scenario.hpp"
#include "dds/config.hpp"
#include "dds/entities.hpp"
#include "dds/exit_counts.hpp"
#include "dds/identity.hpp"
#include "dds/node_options.hpp"
#include "dds/roles.hpp"
#include "dds/signals.hpp"
#include "qcar.h"

namespace qcar::dds {

// The orchestrator ended the run early (an ACTION_END with
// kAbortedRunInputStep): the message says why, as the orchestrator does.
class RunEndedByOrchestrator : public RunAborted {
 public:
  using RunAborted::RunAborted;
};

class Participant {
 public:
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;
  virtual ~Participant();

  int run();
  // From any thread: ends the run as `signal` would (Interrupted, exit
  // code 128 + signal), at the next wake-up.
  void interrupt(int signal);
  // How run() ended, in words: empty for a good run.
  const std::string& outcome() const { return outcome_; }

 protected:
  Participant(std::int32_t role, const NodeOptions& options);

  // After the configuration: build what the role needs from scenario_.
  virtual void prepare() = 0;
  // Until every writer has the readers the protocol gives it.
  virtual void await_matches() = 0;
  // Until ACTION_END.
  virtual void serve() = 0;
  // What it counted, said in its last status (dds/exit_counts.hpp).
  virtual ExitCounts exit_counts() const { return {}; }

  // A writer or reader whose matched-status change should wake the waits.
  // wake_by() reads (and so resets) each one's status: a status left
  // triggered makes every later wait return at once, and the main thread
  // then spun against the listeners (a stranger's writer matching our input
  // reader slowed a run five-fold, issue #12).
  void watch_writer(dds_entity_t writer);
  void watch_reader(dds_entity_t reader);

  template <typename... Args>
  void log(const char* format, Args... args) const {
    if (options_.program.empty())
      std::fprintf(stderr, "qcar-%s: ", role_name(role_));
    else
      std::fprintf(stderr, "%s: ", options_.program.c_str());
    std::fprintf(stderr, format, args...);
    std::fprintf(stderr, "\n");
  }

  // One waitset wake-up, bounded by `deadline` (absolute, dds_time());
  // RunAborted "timed out WHAT" once it has passed.
  void wait_until(dds_time_t deadline, const char* what);
  // One waitset wake-up, at the latest at `deadline`; checks for signals and
  // for the orchestrator leaving.
  void wake_by(dds_time_t deadline);

  // JOINED and READY are repeated until the run starts (see
  // docs/protocol.md): a lost announcement must not stall the start.
  void stop_announcing() { announcing_ = false; }
  void report(std::int32_t state, const std::string& message);
  // While JOINED: says (and repeats) what we still wait for, e.g. "waiting
  // for qcar-actuator to read our qcar_command", so that an orchestrator
  // whose start times out can name it.
  void announce_waiting_for(const std::string& what);

  // The GUID each role of our run reported; empty until it has
  // (dds/identity.hpp matches endpoints against it).
  std::string peer(std::int32_t role);
  // Whether statuses tell identities (not in a secure run whose PKI predates that).
  bool knows_identities() const { return status_reader_ > 0; }
  // Throws RunEndedByOrchestrator for `grant` when it is the END of an
  // aborted run, naming the orchestrator's reason (its last progress).
  void check_aborted(const qcar_StepGrant& grant);
  // check_aborted() for an END of an aborted run still unread in the grant reader.
  // After the orchestrator left before the run started: its FAILED progress
  // names why (RunEndedByOrchestrator), if it reached us.
  void check_for_failed_start();
  void check_for_aborted_end();

  const std::int32_t role_;
  const NodeOptions options_;
  RunPartition partition_;
  Waiter waiter_;
  const dds_entity_t guard_;
  dds_entity_t status_writer_ = 0, grant_reader_ = 0;
  // Where our grants come in blocks (StepGrants) if the orchestrator sends
  // them so (docs/protocol.md, "Blocks"); 0: none (a relay, or a secure
  // run whose PKI predates the topic).
  dds_entity_t grant_blocks_reader_ = 0;
  std::string orchestrator_key_;  // GUID of the run configuration's writer
  std::uint64_t run_id_ = 0;
  std::unique_ptr<Scenario> scenario_;
  std::int64_t last_step_ = -1;
  // The run ended normally: the last outputs are worth waiting for. After a
  // failure a dead reader would hold the wait until its lease expires.
  bool served_ = false;
  // Nobody waits for our last status: the orchestrator aborted or left, and a
  // dead peer's reader would hold the wait for acknowledgements for its lease.
  std::atomic<bool> leave_at_once_{false};
  RejectedSamples rejected_;
  // Guards what the listener thread and this one share (last_step_,
  // rejected_ and the role's own state).
  std::mutex state_mutex_;

 private:
  // The run configuration of our run name. Two different ones mean two
  // orchestrators share the name: join neither (docs/protocol.md, "Run names").
  void await_config();
  // Takes the statuses that have arrived (each wake-up does: a sample left
  // unread would keep the waitset triggered) and notes each role's GUID.
  void refresh_peers();

  std::optional<SignalGuard> signal_guard_;  // options_.catch_signals
  std::atomic<int> interrupt_signal_{0};
  std::string outcome_;
  dds_entity_t config_reader_ = 0, status_reader_ = 0, progress_reader_ = 0;
  std::mutex peers_mutex_;  // peers_ and status_reader_: the listeners check matches too
  std::map<std::pair<std::uint64_t, std::int32_t>, std::string> peers_;  // (run id, role) -> GUID
  std::vector<dds_entity_t> watched_writers_, watched_readers_;
  bool orchestrator_seen_ = false;
  std::uint64_t status_seq_ = 0;
  qcar_ParticipantStatus last_status_{};  // the last written (state_mutex_)
  bool last_status_reached_orchestrator_ = false;
  static constexpr dds_duration_t kAnnouncementPeriod = DDS_MSECS(500);
  // How long the last status may take to reach a live orchestrator at exit.
  static constexpr dds_duration_t kLastStatusDeadline = DDS_SECS(5);
  std::atomic<bool> announcing_{false};
  std::int32_t announced_state_ = 0;
  std::string announced_message_;
  dds_time_t next_announcement_ = 0;
};

// Makes and runs one member, with the bounded teardown; the process's exit
// code. `program` prefixes what is said on stderr.
int run_participant(const std::string& program, const std::function<std::unique_ptr<Participant>()>& make);

}  // namespace qcar::dds
