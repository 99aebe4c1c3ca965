#include "dds/participant.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <iterator>
#include <optional>

#include "common/errors.hpp"
#include "dds/process.hpp"
#include "dds/wire.hpp"

namespace qcar::dds {

Participant::Participant(std::int32_t role, const NodeOptions& options)
    : role_(role),
      options_(options),
      partition_(options.dds.domain,
                   secured_config(with_lease(select_config(options.dds.dds_config), options.dds.lease_s),
                                  options.dds.security_dir, role_info(role).identity),
                   partition_for(options.run_name)),
      waiter_(partition_),
      guard_(partition_.guard_condition()) {
  if (options_.catch_signals) signal_guard_.emplace(guard_, false);
  config_reader_ =
      partition_.reader(partition_.topic(&qcar_RunConfig_desc, kRunConfigTopic), run_config_qos().get());
  const dds_entity_t status_topic = partition_.topic(&qcar_ParticipantStatus_desc, kStatusTopic);
  status_writer_ = partition_.writer(status_topic, status_qos().get());
  // The other participants' statuses carry their GUIDs: matching is by
  // identity, not by count (docs/protocol.md, "Identity").
  // A secure run whose PKI predates identity matching: permissions keep
  // strangers out, so counting the matches is safe there.
  status_reader_ = partition_.optional_reader(status_topic, status_qos().get(), [this](const char* why) {
    log("warning: cannot read qcar_status (%s): matching by count; run deploy/security/make-pki.sh DIR again", why);
  });
  // Our grants may come in blocks: the grant reader's user data says that
  // we read them, so that the orchestrator sends them so (docs/protocol.md, "Blocks").
  const Qos grant_qos = lockstep_qos();
  if (*role_info(role_).grant_blocks_topic != '\0') {
    try {
      grant_blocks_reader_ =
          partition_.optional_reader(partition_.topic(&qcar_StepGrants_desc, role_info(role_).grant_blocks_topic),
                                     lockstep_qos().get(), [](const char*) {});
    } catch (const DdsError&) {
      grant_blocks_reader_ = 0;  // a PKI that predates the topic: one grant at a time
    }
    if (grant_blocks_reader_ > 0)
      dds_qset_userdata(grant_qos.get(), kGrantBlocksUserData, std::strlen(kGrantBlocksUserData));
  }
  grant_reader_ =
      partition_.reader(partition_.topic(&qcar_StepGrant_desc, role_info(role_).grant_topic), grant_qos.get());
  // Only read when the orchestrator aborts, for its reason. Optional like its
  // writer: a secure run whose PKI predates it goes on without the reason.
  try {
    progress_reader_ = partition_.optional_reader(partition_.topic(&qcar_RunProgress_desc, kProgressTopic),
                                                    run_config_qos().get(), [](const char*) {});
  } catch (const DdsError&) {
    progress_reader_ = 0;
  }
  waiter_.attach_data(config_reader_);
  waiter_.attach_data(grant_reader_);
  watch_reader(grant_reader_);
  watch_reader(config_reader_);  // its orchestrator's leaving wakes us (wake_by())
  // Its match can be the last one await_matches() waits for: it must wake us.
  if (grant_blocks_reader_ > 0) {
    waiter_.attach_data(grant_blocks_reader_);
    watch_reader(grant_blocks_reader_);
  }
  watch_writer(status_writer_);
  if (status_reader_ > 0) waiter_.attach_data(status_reader_);
  waiter_.attach_guard(guard_);
}

Participant::~Participant() {
  // Let the last status reach the orchestrator before leaving: first its
  // reader must have matched ours (a wait for acknowledgements ends at once
  // while none has), then it must acknowledge. A participant that fails on
  // the configuration leaves within a millisecond of joining, and on a
  // loaded machine the orchestrator may not have matched it by then: its
  // words were lost, and the run said "never seen" after its timeout.
  if (leave_at_once_) return;
  const dds_time_t deadline = dds_time() + kLastStatusDeadline;
  if (!orchestrator_key_.empty())
    while (!reaches_all(status_writer_, {orchestrator_key_}) && dds_time() < deadline &&
           (hears_writer(config_reader_, orchestrator_key_) || hears_writer(grant_reader_, orchestrator_key_)))
      dds_sleepfor(DDS_MSECS(5));
  {
    // Written before that match (the configuration failed within a
    // millisecond of joining, on a loaded machine): it never reached the
    // orchestrator, which said "never seen". Again, now that it can.
    const std::lock_guard<std::mutex> lock(state_mutex_);
    if (!last_status_reached_orchestrator_ && !orchestrator_key_.empty() &&
        reaches_all(status_writer_, {orchestrator_key_}))
      dds_write(status_writer_, &last_status_);
  }
  dds_wait_for_acks(status_writer_, std::max<dds_duration_t>(deadline - dds_time(), DDS_MSECS(100)));
}

void Participant::check_for_aborted_end() {
  // Read, not taken: the grants are the serving thread's.
  std::optional<qcar_StepGrant> end;
  const auto look = [&](const qcar_StepGrant& g) {
    if (g.run_id == run_id_ && g.role == role_ && g.action == qcar_ACTION_END && g.input_step == kAbortedRunInputStep)
      end = g;
  };
  read_unread<qcar_StepGrant>(grant_reader_, [&](const qcar_StepGrant& g, const dds_sample_info_t&) { look(g); });
  if (grant_blocks_reader_ > 0)
    read_unread<qcar_StepGrants>(grant_blocks_reader_, [&](const qcar_StepGrants& b, const dds_sample_info_t&) {
      for (uint32_t i = 0; i < b.grants._length; ++i) look(b.grants._buffer[i]);
    });
  if (end) check_aborted(*end);
}

void Participant::check_for_failed_start() {
  if (progress_reader_ <= 0) return;
  std::string reason;
  take_all<qcar_RunProgress>(progress_reader_, [&](const qcar_RunProgress& p, const dds_sample_info_t&) {
    if (p.run_id == run_id_ && p.state == qcar_PROGRESS_FAILED) reason = p.message;
  });
  // A failed start-up (a peer's error, a duplicate role, a timeout) is
  // named by the orchestrator's last progress: it ended no running run.
  if (!reason.empty())
    throw RunEndedByOrchestrator("the orchestrator ended the run before it started: " +
                                 reason.substr(0, reason.find('\n')));
}

void Participant::check_aborted(const qcar_StepGrant& grant) {
  if (grant.action != qcar_ACTION_END || grant.input_step != kAbortedRunInputStep) return;
  leave_at_once_ = true;
  // Published just before the END, by another writer: it may be a moment behind.
  std::string reason;
  const dds_time_t deadline = dds_time() + DDS_MSECS(50);
  while (progress_reader_ > 0 && reason.empty()) {
    take_all<qcar_RunProgress>(progress_reader_, [&](const qcar_RunProgress& p, const dds_sample_info_t&) {
      if (p.run_id == run_id_ && p.state == qcar_PROGRESS_FAILED) reason = p.message;
    });
    if (!reason.empty() || dds_time() >= deadline) break;
    dds_sleepfor(DDS_MSECS(2));
  }
  throw RunEndedByOrchestrator("the orchestrator aborted the run at step " + std::to_string(grant.grant_step - 1) +
                               ": " + (reason.empty() ? "see its summary.json" : reason.substr(0, reason.find('\n'))));
}

int Participant::run() {
  try {
    await_config();
    // Said before the prepare callback, which may take long: the orchestrator
    // then reports "joined, in its prepare", not "never seen".
    report(qcar_STATE_JOINED, "in its prepare");
    prepare();
    report(qcar_STATE_JOINED, "");
    await_matches();
    report(qcar_STATE_READY, "");
    serve();
    served_ = true;
    report(qcar_STATE_EXITING, encode_exit_counts(exit_counts()));
    return 0;
  } catch (const Interrupted& e) {
    outcome_ = e.what();
    report(qcar_STATE_EXITING, e.what());
    log("%s", e.what());
    return exit_code_for_signal(e.signal);
  } catch (const RunEndedByOrchestrator& e) {
    outcome_ = e.what();
    report(qcar_STATE_EXITING, e.what());
    log("%s", e.what());
    return kExitFailed;
  } catch (const std::exception& e) {
    outcome_ = e.what();
    report(qcar_STATE_ERROR, e.what());
    log("error: %s", e.what());
    return exit_code_for(e);  // 2 for bad input
  }
}

void Participant::interrupt(int signal) {
  int none = 0;
  interrupt_signal_.compare_exchange_strong(none, signal);  // the first one counts
  dds_set_guardcondition(guard_, true);
}

void Participant::watch_writer(dds_entity_t writer) {
  waiter_.attach_status(writer, DDS_PUBLICATION_MATCHED_STATUS);
  watched_writers_.push_back(writer);
}

void Participant::watch_reader(dds_entity_t reader) {
  waiter_.attach_status(reader, DDS_SUBSCRIPTION_MATCHED_STATUS);
  watched_readers_.push_back(reader);
}

void Participant::wait_until(dds_time_t deadline, const char* what) {
  wake_by(deadline);
  if (dds_time() >= deadline) throw RunAborted(std::string("timed out ") + what);
}

void Participant::wake_by(dds_time_t deadline) {
  const dds_time_t now = dds_time();
  const dds_time_t until = announcing_ ? std::min(deadline, next_announcement_) : deadline;
  if (now < until) waiter_.wait(until - now);
  if (announcing_ && dds_time() >= next_announcement_) {
    std::pair<std::int32_t, std::string> last;
    {
      const std::lock_guard<std::mutex> lock(state_mutex_);
      last = {announced_state_, announced_message_};
    }
    report(last.first, last.second);
  }
  bool triggered = false;
  dds_take_guardcondition(guard_, &triggered);
  if (terminating_signal() != 0) throw Interrupted(terminating_signal());
  if (interrupt_signal_ != 0) throw Interrupted(interrupt_signal_);
  // Our orchestrator's grant or configuration writer, by identity: another
  // orchestrator's under the run name (one that refuses for the clash)
  // comes and goes. Its configuration came from a live writer, so it has
  // been seen since we joined: if it dies before our grant reader has
  // matched, we leave now, not at our config-timeout.
  if (!orchestrator_key_.empty()) {
    if (hears_writer(grant_reader_, orchestrator_key_) || hears_writer(config_reader_, orchestrator_key_))
      orchestrator_seen_ = true;
    else if (orchestrator_seen_) {
      leave_at_once_ = true;
      // Its END of an aborted run may still wait in our reader (it left right
      // after sending it, and our listener is behind): that END says why.
      check_for_aborted_end();
      check_for_failed_start();
      throw RunAborted("the orchestrator disappeared (its grant and configuration writers are gone)");
    }
  }
  for (dds_entity_t writer : watched_writers_) publication_matched(writer);  // resets the status trigger
  for (dds_entity_t reader : watched_readers_) subscription_matched(reader);
  refresh_peers();
}

void Participant::await_config() {
  const dds_time_t deadline = dds_time() + static_cast<dds_duration_t>(options_.config_timeout_s * 1e9);
  std::map<uint64_t, std::string> seen;               // run id -> scenario
  std::map<uint64_t, std::string> orchestrator_keys;  // run id -> GUID of the config's writer
  while (seen.empty()) {
    take_all<qcar_RunConfig>(config_reader_, [&](const qcar_RunConfig& c, const dds_sample_info_t& info) {
      if (options_.run_id != 0 && c.run_id != options_.run_id) return;
      const std::optional<int> version = writer_wire_protocol(config_reader_, info.publication_handle);
      if (!version) return;  // its writer has gone: no run to join there
      if (*version != kWireProtocol)
        throw ProtocolError(
            "the orchestrator of run '" + options_.run_name + "' speaks " + wire_protocol_words(*version) +
            ", this participant wire protocol " + std::to_string(kWireProtocol) +
            ": use programs of one qcar release (docs/protocol.md, \"Versions\")");
      seen.emplace(c.run_id, c.scenario_toml != nullptr ? c.scenario_toml : "");
      orchestrator_keys[c.run_id] = writer_participant(config_reader_, info.publication_handle);
    });
    if (!seen.empty()) break;
    char what[160];
    std::snprintf(what, sizeof what, "after %.3g s waiting for the run configuration of run '%s'",
                  options_.config_timeout_s, options_.run_name.c_str());
    wait_until(deadline, what);
  }
  if (seen.size() > 1) {
    char what[256];
    std::snprintf(what, sizeof what,
                  "two orchestrators publish a run named '%s' (run ids %016llx and %016llx): joined neither; run "
                  "names must be unique",
                  options_.run_name.c_str(), static_cast<unsigned long long>(seen.begin()->first),
                  static_cast<unsigned long long>(std::next(seen.begin())->first));
    throw RunAborted(what);
  }
  run_id_ = seen.begin()->first;
  orchestrator_key_ = orchestrator_keys[run_id_];
  if (orchestrator_key_.empty()) throw RunAborted("cannot identify the orchestrator's participant");
  orchestrator_seen_ = true;  // its configuration's writer was alive
  // The orchestrator repeats the configuration until everyone has joined:
  // the repeats must not wake us (keep-last 1 holds at most one of them).
  waiter_.detach_data(config_reader_);
  scenario_ = std::make_unique<Scenario>(load_scenario_text(seen.begin()->second, "run configuration"));
  log("joined run '%s' (run id %016llx)", options_.run_name.c_str(), static_cast<unsigned long long>(run_id_));
}

void Participant::report(std::int32_t state, const std::string& message) {
  const std::lock_guard<std::mutex> lock(state_mutex_);
  announcing_ = state == qcar_STATE_JOINED || state == qcar_STATE_READY;
  announced_state_ = state;
  announced_message_ = message;
  next_announcement_ = dds_time() + kAnnouncementPeriod;
  qcar_ParticipantStatus s{};
  s.run_id = run_id_;
  s.role = role_;
  s.seq_no = ++status_seq_;
  s.send_time_ns = wall_clock_ns();
  s.state = state;
  s.at_step = last_step_;
  s.pid = getpid();
  dds_guid_t guid;
  if (dds_get_guid(partition_.dds_participant(), &guid) == DDS_RETCODE_OK) std::copy(guid.v, guid.v + 16, s.guid);
  copy_bounded(s.host, host_name());
  copy_bounded(s.message, message);
  s.rejected_wrong_run = rejected_.wrong_run;
  s.rejected_duplicate = rejected_.duplicate;
  s.rejected_stale = rejected_.stale;
  s.rejected_unexpected = rejected_.unexpected;
  // Best effort: a failure to report must not hide the original error.
  dds_write(status_writer_, &s);
  // A volatile writer gives a reader that matches later none of what it
  // wrote before: the last status is written again once the orchestrator's
  // reader has matched (~Participant), if it had not yet.
  last_status_ = s;
  last_status_reached_orchestrator_ = !orchestrator_key_.empty() && reaches_all(status_writer_, {orchestrator_key_});
}

void Participant::announce_waiting_for(const std::string& what) {
  const std::string message = "waiting for " + what;
  {
    const std::lock_guard<std::mutex> lock(state_mutex_);
    if (announced_state_ == qcar_STATE_JOINED && announced_message_ == message) return;
  }
  report(qcar_STATE_JOINED, message);
}

void Participant::refresh_peers() {
  if (status_reader_ < 0) return;
  const std::lock_guard<std::mutex> lock(peers_mutex_);
  take_all<qcar_ParticipantStatus>(status_reader_, [&](const qcar_ParticipantStatus& st, const dds_sample_info_t&) {
    // Kept by run (ours may not be known yet). The first GUID a role
    // reports stands: a later claim to the role cannot replace it.
    if (st.role != role_ && peers_.size() < 1024) peers_.emplace(std::make_pair(st.run_id, st.role), hex_guid(st.guid));
  });
}

std::string Participant::peer(std::int32_t role) {
  refresh_peers();
  const std::lock_guard<std::mutex> lock(peers_mutex_);
  const auto it = peers_.find({run_id_, role});
  return it == peers_.end() ? std::string() : it->second;
}

int run_participant(const std::string& program, const std::function<std::unique_ptr<Participant>()>& make) {
  std::unique_ptr<Participant> participant;
  int code = 0;
  try {
    participant = make();
    code = participant->run();
  } catch (const InputError& e) {
    std::fprintf(stderr, "%s: error: %s\n", program.c_str(), e.what());
    code = 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", program.c_str(), e.what());
    code = 1;
  }
  leave_dds_within(kTeardownDeadline, program, code, [&] { participant.reset(); });
  return code;
}

}  // namespace qcar::dds
