// The run's membership, for DdsTransport (dds_transport.hpp): its
// configuration and the name clash, the participants' statuses and their
// start-up, their liveness and errors, the progress for watchers, and the
// report of who took part.
#include <algorithm>
#include <cstdio>
#include <string>

#include "common/utf8.hpp"
#include "dds/config.hpp"
#include "dds/exit_counts.hpp"
#include "dds/process.hpp"
#include "dds/roles.hpp"
#include "dds/wire.hpp"
#include "orchestrator/dds_transport.hpp"

namespace qcar::orchestrator {

void DdsTransport::publish_progress(std::int32_t state, std::int64_t rows, const StepRecord* last,
                                    const RunMetrics& metrics, const std::string& message) {
  if (progress_writer_ < 0) return;
  qcar_RunProgress p{};
  p.run_id = run_id_;
  p.seq_no = ++progress_seq_;
  p.send_time_ns = dds::wall_clock_ns();
  if (progress_start_ns_ == 0) progress_start_ns_ = p.send_time_ns;
  p.state = state;
  p.rows = rows;
  p.total_rows = scenario_.run.steps() + 1;
  p.wall_elapsed_ns = p.send_time_ns - progress_start_ns_;
  if (last != nullptr) {
    p.sim_time_ns = last->sensor().time_ns;
    p.body_disp = last->sensor().state[1];
    p.susp_travel = last->sensor().state[1] - last->sensor().state[0];
    p.force_cmd = last->command().force_N;
    p.force_applied = last->applied().force_N;
  }
  p.rms_body_acc = metrics.rms_body_acc;
  p.peak_body_disp = metrics.peak_body_disp;
  p.peak_susp_travel = metrics.peak_susp_travel;
  p.rms_tire_load = metrics.rms_tire_load;
  std::snprintf(p.message, sizeof p.message, "%s", message.c_str());
  // A watcher is not part of the run: its absence or slowness must not stop it.
  dds_write(progress_writer_, &p);
  dds_write_flush(progress_writer_);
}

void DdsTransport::publish_config() {
  if (config_writer_ <= 0) return;  // withdrawn: the run is over
  const std::string toml = to_run_config_toml(scenario_.values);
  qcar_RunConfig c{};
  c.run_id = run_id_;
  c.seq_no = 1;
  // The first publication's time, kept by the repeats: of two orchestrators
  // under one run name, the earlier one goes on.
  if (config_first_published_ns_ == 0) config_first_published_ns_ = dds::wall_clock_ns();
  c.send_time_ns = config_first_published_ns_;
  c.step_ns = scenario_.run.step_ns;
  c.last_step = scenario_.run.steps();
  c.scenario_toml = const_cast<char*>(toml.c_str());
  dds::check(dds_write(config_writer_, &c), "dds_write(run config)");
  dds_write_flush(config_writer_);
}

void DdsTransport::check_name_clash() {
  if (config_reader_ < 0) return;
  dds::take_all<qcar_RunConfig>(config_reader_, [&](const qcar_RunConfig& c, const dds_sample_info_t&) {
    if (c.run_id == run_id_ || other_runs_.count(c.run_id) > 0) return;
    // Both orchestrators compare the same two (first publication, run id)
    // pairs, so they agree on which is first, whenever each hears the other:
    // a run that started before it heard an earlier one (discovery is slow
    // on a loaded host) stops too, so that of two at most one goes on.
    const bool other_is_first =
        c.send_time_ns != config_first_published_ns_ ? c.send_time_ns < config_first_published_ns_ : c.run_id < run_id_;
    char what[640];
    if (other_is_first) {
      std::snprintf(what, sizeof what,
                    "%sanother orchestrator is already running run '%s' (run id %016llx, first published %.3f s "
                    "before this one): run names must be unique among the runs that share a DDS domain; choose "
                    "another --run, or wait: an orchestrator gives its name up as its run ends, within %lld s of it "
                    "even if its teardown hangs, and within its lease (%.3g s) if it dies",
                    running_ ? ("at step " + std::to_string(current_step_) + ": ").c_str() : "",
                    options_.run_name.c_str(), static_cast<unsigned long long>(c.run_id),
                    static_cast<double>(config_first_published_ns_ - c.send_time_ns) / 1e9,
                    static_cast<long long>(dds::kTeardownDeadline.count()),
                    options_.lease_s > 0 ? options_.lease_s : 1.0);
      throw RunAborted(what);
    }
    other_runs_.insert(c.run_id);  // warned once
    std::fprintf(stderr,
                 "qcar: warning: another orchestrator started a run named '%s' (run id %016llx) after this one; it "
                 "stops as soon as it hears this one, and this run goes on\n",
                 options_.run_name.c_str(), static_cast<unsigned long long>(c.run_id));
  });
}

void DdsTransport::take_statuses() {
  dds::take_all<qcar_ParticipantStatus>(status_reader_, [&](const qcar_ParticipantStatus& s, const dds_sample_info_t&) {
    if (s.run_id != run_id_) return;
    // A role this run does not have is a stranger's: ignored, and counted.
    if (std::find(roles_.begin(), roles_.end(), s.role) == roles_.end()) {
      ++rejected_.unexpected;
      return;
    }
    const auto known = statuses_.find(s.role);
    if (known != statuses_.end() && known->second.info.guid != dds::hex_guid(s.guid)) {
      // Two processes in one role: each would take the other's grants.
      const ParticipantInfo& first = known->second.info;
      const std::string both = first.host + " pid " + std::to_string(first.pid) + " and " + s.host + " pid " +
                               std::to_string(s.pid);
      if (finishing_) return;
      // Once the run has started the first participant of a role stands: a
      // late one is ignored and counted (its grants fail it: it joined a
      // running run), and the run goes on.
      if (running_) {
        ++rejected_.unexpected;
        if (late_duplicates_.insert(dds::hex_guid(s.guid)).second)
          std::fprintf(stderr,
                       "qcar: warning: at step %lld: a second %s (%s pid %lld) joined run '%s', which has one: "
                       "ignored, the first stands\n",
                       static_cast<long long>(current_step_), dds::role_name(s.role),
                       printable_text(s.host).c_str(), static_cast<long long>(s.pid), options_.run_name.c_str());
        return;
      }
      // At start-up (the two joined within moments of each other) neither
      // can be told to be first: the run is refused, naming both.
      throw RunAborted("two participants joined run '" + options_.run_name + "' as the " + dds::role_name(s.role) +
                       ": " + both + "; a run takes one per role: stop one of them");
    }
    Status& st = statuses_[s.role];
    const std::int64_t now = dds::wall_clock_ns();
    if (st.heard_ns == 0) st.heard_ns = now;
    if (s.state == qcar_STATE_READY && st.ready_ns == 0) st.ready_ns = now;
    st.state = s.state;
    st.at_step = s.at_step;
    st.message = s.message;
    const dds::ExitReport last_words =
        s.state == qcar_STATE_EXITING ? dds::decode_exit_message(s.message) : dds::ExitReport{};
    st.info = {dds::role_name(s.role),
               s.host,
               dds::hex_guid(s.guid),
               s.pid,
               last_words.message,
               last_words.counts,
               {s.rejected_wrong_run, s.rejected_duplicate, s.rejected_stale, s.rejected_unexpected},
               /*recorded_from=*/std::string()};  // report() fills it in
  });
}

// A participant that fails reports ERROR, waits for our acknowledgement and
// leaves. Cyclone may deliver its writer's departure before that status
// (another thread): wait briefly for its last words before calling it lost.
bool DdsTransport::last_words_from(std::int32_t role) {
  const dds_time_t deadline = dds_time() + DDS_MSECS(250);
  for (;;) {
    take_statuses();
    const auto st = statuses_.find(role);
    if (st != statuses_.end() && (st->second.state == qcar_STATE_ERROR || st->second.state == qcar_STATE_EXITING))
      return true;
    if (dds_time() >= deadline) return false;
    dds_sleepfor(DDS_MSECS(5));
  }
}

void DdsTransport::check_producer_gone(std::int32_t role) {
  if (last_words_from(role)) {  // it said why: its error (also at a step granted ahead), or that it left
    const Status& said = statuses_.at(role);
    if (said.state == qcar_STATE_ERROR) {
      // An error at a step the rows have not reached yet (it ran ahead on
      // its grants): what it sent before is in our readers, and the rows up
      // to its step may still complete from it, as in process. They get a
      // moment; check_statuses() throws once the rows reach the step.
      const std::int64_t now = dds::wall_clock_ns();
      const auto grace = error_grace_until_.try_emplace(role, now + kErrorGraceNs).first;
      if (said.at_step > current_step_ && now < grace->second) return;
      throw participant_error(role, said);
    }
    check_statuses();
  }
  // Gone, or alive but silent past its lease (stopped, or starved on a loaded machine).
  const auto st = statuses_.find(role);
  const std::string alive =
      st == statuses_.end() ? "" : dds::describe_if_alive(st->second.info.host, st->second.info.pid);
  throw RunAborted(std::string("lost the ") + dds::role_name(role) + " at step " + std::to_string(current_step_) +
                   (alive.empty() ? " (its writer is gone: the process died or left)"
                                  : " (not responding: " + alive +
                                        "; its DDS lease ran out; on a loaded machine a longer --lease helps)"));
}

RunAborted DdsTransport::participant_error(std::int32_t role, const Status& st) {
  return RunAborted(std::string("the ") + dds::role_name(role) + " reported an error at step " +
                    std::to_string(st.at_step) + ": " + st.message);
}

void DdsTransport::check_statuses() {
  for (auto& [role, st] : statuses_) {
    if (st.state == qcar_STATE_ERROR && finishing_) {
      // After the last row: the participant was on a step granted ahead
      // that the run did not reach; it left, and the rows stand.
      st.info.exit_message = "error after the run's last row: " + st.message;
      continue;
    }
    // A participant runs up to run.lookahead steps ahead of the rows;
    // its error at such a step counts once the run reaches that step.
    if (st.state == qcar_STATE_ERROR && (st.at_step <= current_step_ || !running_))
      throw participant_error(role, st);
    if (st.state == qcar_STATE_EXITING && !finishing_)
      throw RunAborted(std::string("the ") + dds::role_name(role) + " left the run at step " +
                       std::to_string(st.at_step) + (st.message.empty() ? "" : ": " + st.message));
  }
}

void DdsTransport::await_participants() {
  // The participants not READY, each with what it said it waits for.
  auto missing = [&] {
    std::string names;
    for (std::int32_t role : roles_) {
      const auto it = statuses_.find(role);
      if (it != statuses_.end() && it->second.state == qcar_STATE_READY) continue;
      const std::string said = it == statuses_.end() ? "" : it->second.message;
      names +=
          std::string(names.empty() ? "" : ", ") + dds::role_info(role).program +
          (it == statuses_.end() ? " (never seen)"
                                 : " (joined, " + (said.empty() ? std::string("waiting for its peers") : said) + ")");
    }
    return names;
  };
  // What the orchestrator itself still waits for once all are READY, in
  // words; empty when the run may start.
  std::string waiting_for;
  const auto ready = [&] {
    waiting_for.clear();
    if (!missing().empty()) return false;
    for (const auto& [role, writer] : grant_writers_)
      if (dds::publication_matched(writer) < 1) {
        waiting_for = std::string(dds::role_info(role).program) + " to read its grants";
        return false;
      }
    // Grants in blocks to each participant whose grant reader says it reads
    // them, once our StepGrants writer has matched its reader.
    pending_grants_.clear();
    for (const auto& [role, writer] : grant_blocks_writers_) {
      const std::string& guid = statuses_.at(role).info.guid;
      if (writer <= 0 || !dds::reaches_with(grant_writers_.at(role), guid, dds::kGrantBlocksUserData)) continue;
      if (!dds::reaches_all(writer, {guid})) {
        waiting_for = std::string(dds::role_info(role).program) + " to read its grant blocks";
        return false;
      }
      pending_grants_[role];
    }
    // Losing a producer is detected by its writer unmatching: it must have
    // matched first, by identity (a stranger's writer must not pass for the
    // producer's). One that records in batches says so on its output
    // writer; its records writer must have matched too.
    for (const Collected& c : collected_) {
      const std::int32_t role = c.producer;
      const dds_entity_t output_reader = c.reader;
      const std::string& guid = statuses_.at(role).info.guid;
      if (!dds::hears_writer(output_reader, guid)) {
        waiting_for = std::string(dds::role_info(role).program) + "'s output writer";
        return false;
      }
      records_from_[role] =
          records_readers_.at(role) > 0 && dds::hears_writer(output_reader, guid, dds::kRecordsUserData);
      if (records_from_[role] && !dds::hears_writer(records_readers_.at(role), guid)) {
        waiting_for = std::string(dds::role_info(role).program) + "'s records writer";
        return false;
      }
    }
    return true;
  };
  // The configuration is re-published every 0.5 s until every role has
  // joined: a participant that missed it must not stall the start.
  const auto joined = [&] {
    for (std::int32_t role : roles_)
      if (statuses_.count(role) == 0) return false;
    return true;
  };
  const std::int64_t deadline = dds::wall_clock_ns() + static_cast<std::int64_t>(options_.discovery_timeout_s * 1e9);
  const std::int64_t heard_the_domain_at = joined_domain_ns_ + (options_.run_name_is_fresh ? 0 : kNameClashListenNs);
  const auto may_start = [&] { return dds::wall_clock_ns() >= heard_the_domain_at && ready(); };
  try {
    std::int64_t republish_at = dds::wall_clock_ns() + 500'000'000;
    for (;;) {
      // Each wake-up is in the future: a wait whose wake-up has passed would spin.
      const std::int64_t now = dds::wall_clock_ns();
      const std::int64_t wake_at = now < heard_the_domain_at ? std::min(republish_at, heard_the_domain_at) : republish_at;
      wait_until([&] { return may_start() || dds::wall_clock_ns() >= wake_at; }, deadline, options_.discovery_timeout_s,
                 "for the participants of run '" + options_.run_name + "'", wake_at);
      if (may_start()) break;
      if (dds::wall_clock_ns() < republish_at) continue;
      republish_at = dds::wall_clock_ns() + 500'000'000;
      if (!joined()) publish_config();
    }
  } catch (const RunAborted& e) {
    const std::string who = missing();
    throw RunAborted(std::string(e.what()) + (who.empty() ? "" : "; not ready: " + who) +
                     (waiting_for.empty() ? "" : "; the orchestrator waits for " + waiting_for));
  }
  may_start_ns_ = dds::wall_clock_ns();
  // Each producer's writers, known now by identity: a producer that fails
  // leaves at once, maybe before the orchestrator took its first sample,
  // and a departed writer's participant can no longer be asked.
  for (const Collected& c : collected_) {
    const std::string& guid = statuses_.at(c.producer).info.guid;
    producer_writers_.learn(c.reader, guid);
    if (records_from_[c.producer]) producer_writers_.learn(records_readers_.at(c.producer), guid);
  }
  running_ = true;
  if (scenario_.run.pacing != Pacing::kRealtime) {
    // Lockstep: the participants run ahead on the grants; the outputs are
    // collected on a timer rather than waking on each of them.
    for (const Collected& c : collected_) waiter_.detach_data(c.reader);
    collecting_ = true;
    // A producer that records in batches sends each output to the
    // orchestrator only in its records: reading its output topic as well
    // would have every sample sent to us twice.
    for (const Collected& c : collected_)
      if (records_from_[c.producer]) dds::check(dds_delete(c.reader), "dds_delete(output reader)");
  }
  // Real time: step 0 is released a little after everyone is ready.
  started_ns_ = dds::wall_clock_ns() + (scenario_.run.pacing == Pacing::kRealtime ? 20'000'000 : 0);
}

void DdsTransport::withdraw_config() {
  if (config_writer_ <= 0) return;
  // Gone from the domain with its writer (transient-local data is the
  // writer's): a new run of this name may start while we tear down.
  dds_delete(config_writer_);
  config_writer_ = 0;
}

void DdsTransport::abort_run() {
  if (!running_ || finishing_) return;
  finishing_ = true;
  for (std::int32_t role : roles_) grant(role, qcar_ACTION_END, current_step_ + 1, dds::kAbortedRunInputStep);
  flush_grants();
  // The survivors' last words before we leave the domain. A survivor whose
  // last status finds our readers gone waits for their acknowledgement
  // until it notices that we left (1 s under load), and qcar run then
  // spent its whole grace on it; and one whose END had not reached it yet
  // said "the orchestrator disappeared" instead of the abort's reason.
  const auto all_said = [&] {
    for (std::int32_t role : roles_) {
      const auto it = statuses_.find(role);
      if (it == statuses_.end()) continue;  // never heard: nobody to wait for
      const Status& st = it->second;
      if (st.state == qcar_STATE_EXITING || st.state == qcar_STATE_ERROR) continue;
      // Gone: its writer has left, or its process has (the one that failed,
      // killed, whose writer stays matched until its lease runs out).
      if (!dds::hears_writer(status_reader_, st.info.guid) || dds::known_dead(st.info.host, st.info.pid)) continue;
      return false;
    }
    return true;
  };
  const dds_time_t deadline = dds_time() + kSurvivorsLastWordsNs;
  for (take_statuses(); !all_said() && dds_time() < deadline; take_statuses())
    waiter_.wait(std::min<dds_duration_t>(DDS_MSECS(10), deadline - dds_time()));
}

DistributedReport DdsTransport::report(std::int64_t rows) const {
  DistributedReport r;
  r.run_name = options_.run_name;
  r.run_id = run_id_;
  for (std::int32_t role : roles_) {
    const auto it = statuses_.find(role);
    if (it == statuses_.end()) continue;
    r.participants.push_back(it->second.info);
    const auto after_joining = [&](std::int64_t ns) {
      return ns > 0 ? static_cast<double>(ns - joined_domain_ns_) / 1e9 : -1.0;
    };
    r.participants.back().joined_s = after_joining(it->second.heard_ns);
    r.participants.back().ready_s = after_joining(it->second.ready_ns);
    for (const Collected& c : collected_) {
      if (c.producer != role) continue;
      const auto batched = records_from_.find(role);
      const bool from_records = batched != records_from_.end() && batched->second;
      r.participants.back().recorded_from = from_records ? dds::role_info(role).records_topic : c.connection->topic;
    }
  }
  r.long_waits = long_waits_;
  // Each lockstep input's, as its consumer measured it.
  for (std::size_t i = 0; i < graph::connections().size(); ++i)
    for (const Collected& c : collected_)
      if (c.input_connection == static_cast<int>(i))
        r.link_latency.emplace_back(graph::connections()[i].name, link_ns_[i].stats());
  // The steps' time: up to the last complete row, not the analysis after it.
  const std::int64_t end = last_row_ns_ > 0 ? last_row_ns_ : finished_ns_ > 0 ? finished_ns_ : dds::wall_clock_ns();
  r.wall_time_s = started_ns_ > 0 ? static_cast<double>(end - started_ns_) / 1e9 : 0.0;
  r.wall_time_per_step_us = rows > 0 ? r.wall_time_s * 1e6 / static_cast<double>(rows) : 0.0;
  r.start_up_s = may_start_ns_ > 0 ? static_cast<double>(may_start_ns_ - joined_domain_ns_) / 1e9 : 0.0;
  r.block = scenario_.run.block;
  r.teardown_s = exited_ns_ > 0 ? static_cast<double>(exited_ns_ - finished_ns_) / 1e9 : -1.0;
  if (scenario_.run.pacing != Pacing::kRealtime) r.step_time = step_time_ns_.stats();
  r.realtime = scenario_.run.pacing == Pacing::kRealtime;
  r.overruns = overruns_;
  r.rejected = rejected_;
  return r;
}

}  // namespace qcar::orchestrator
