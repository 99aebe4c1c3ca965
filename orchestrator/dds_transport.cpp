#include "orchestrator/dds_transport.hpp"

#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include "dds/config.hpp"
#include "dds/connections.hpp"
#include "dds/process.hpp"
#include "dds/roles.hpp"
#include "dds/signals.hpp"
#include "dds/wire.hpp"

namespace qcar::orchestrator {
namespace {

std::uint64_t fresh_run_id() {
  std::random_device device;
  std::uint64_t id = 0;
  while (id == 0) id = (static_cast<std::uint64_t>(device()) << 32) ^ device();
  return id;
}

// The type of each recorded producer's records samples (docs/protocol.md,
// "Records in batches"); its topics are the connection table's.
struct ProducerRecords {
  std::int32_t role;
  const dds_topic_descriptor_t* records_type;
};
const ProducerRecords kProducers[] = {{qcar_ROLE_PLANT, &qcar_SensorRecords_desc},
                                      {qcar_ROLE_CONTROLLER, &qcar_ForceRecords_desc},
                                      {qcar_ROLE_ACTUATOR, &qcar_ForceRecords_desc}};

}  // namespace

DdsTransport::DdsTransport(const Scenario& scenario, const DistributedOptions& options, std::function<void()> on_wake)
    : scenario_(scenario),
      options_(options),
      on_wake_(std::move(on_wake)),
      roles_(dds::run_roles(scenario)),
      grant_batch_(std::max<std::int64_t>(1, scenario.run.lookahead_steps / 2)),
      run_id_(fresh_run_id()),
      partition_(options.domain,
                 // Grants leave in batches (flush_grants()): a batch to one role in one packet.
                 dds::with_write_batching(
                     dds::secured_config(dds::with_lease(dds::select_config(options.dds_config), options.lease_s),
                                         options.security_dir, dds::role_info(qcar_ROLE_ORCHESTRATOR).identity)),
                 dds::partition_for(options.run_name)),
      waiter_(partition_),
      guard_(partition_.guard_condition()) {
  joined_domain_ns_ = dds::wall_clock_ns();
  const dds::Qos lockstep = dds::lockstep_qos();
  const dds_entity_t config_topic = partition_.topic(&qcar_RunConfig_desc, dds::kRunConfigTopic);
  config_writer_ = partition_.writer(config_topic, dds::run_config_qos().get());
  // Sees our own configuration too, and any other orchestrator's under our
  // run name. Optional like the progress writer: a secure run whose PKI
  // predates it goes on without the check (its permissions keep strangers out).
  config_reader_ = partition_.optional_reader(config_topic, dds::run_config_qos().get(), [](const char* why) {
    std::fprintf(stderr,
                 "qcar: warning: cannot read qcar_run_config (%s), so another orchestrator under this run name "
                 "goes unnoticed; in secure mode, run deploy/security/make-pki.sh DIR again\n",
                 why);
  });
  for (std::int32_t role : roles_)
    grant_writers_[role] =
        partition_.writer(partition_.topic(&qcar_StepGrant_desc, dds::role_info(role).grant_topic), lockstep.get());
  // Only for watchers: a run goes on without it, e.g. in secure mode with a
  // PKI whose permissions predate the topic.
  progress_writer_ = partition_.optional_writer(
      &qcar_RunProgress_desc, dds::kProgressTopic, dds::run_config_qos().get(), [](const char* why) {
        std::fprintf(stderr,
                     "qcar: warning: cannot publish qcar_progress (%s), so qcar watch will not see this run; in "
                     "secure mode, run deploy/security/make-pki.sh DIR again to add it to the permissions\n",
                     why);
      });
  status_reader_ =
      partition_.reader(partition_.topic(&qcar_ParticipantStatus_desc, dds::kStatusTopic), dds::status_qos().get());
  const auto output_reader = [&](const dds_topic_descriptor_t* type, std::int32_t producer) {
    return partition_.reader(partition_.topic(type, dds::connection_from(producer).topic), lockstep.get());
  };
  sensor_reader_ = output_reader(&qcar_SensorSample_desc, qcar_ROLE_PLANT);
  command_reader_ = output_reader(&qcar_ForceSample_desc, qcar_ROLE_CONTROLLER);
  applied_reader_ = output_reader(&qcar_ForceSample_desc, qcar_ROLE_ACTUATOR);
  for (const ProducerRecords& p : kProducers) {
    dds_entity_t reader = -1;
    try {  // optional: a secure run whose PKI predates it records every output on its own
      reader = partition_.optional_reader(partition_.topic(p.records_type, dds::role_info(p.role).records_topic),
                                          lockstep.get(), [](const char*) {});
    } catch (const dds::DdsError&) {
    }
    records_readers_[p.role] = reader;
    if (reader > 0) waiter_.attach_status(reader, DDS_SUBSCRIPTION_MATCHED_STATUS);
  }
  if (config_reader_ > 0) waiter_.attach_data(config_reader_);
  for (dds_entity_t r : {status_reader_, sensor_reader_, command_reader_, applied_reader_}) {
    waiter_.attach_data(r);
    if (r != status_reader_) waiter_.attach_status(r, DDS_SUBSCRIPTION_MATCHED_STATUS);
  }
  for (const auto& [role, writer] : grant_writers_) waiter_.attach_status(writer, DDS_PUBLICATION_MATCHED_STATUS);
  waiter_.attach_guard(guard_);
}

DdsTransport::~DdsTransport() = default;

void DdsTransport::collect_and_check() {
  check_name_clash();
  take_statuses();
  take_outputs<qcar_SensorSample>(qcar_ROLE_PLANT, sensor_reader_, [&](const qcar_SensorSample& s) {
    if (!admit(s, sensors_, qcar_ROLE_PLANT)) return;
    check_input_step(qcar_ROLE_PLANT, s.sample_step, s.input_step);
    sensors_.emplace(s.sample_step, dds::from_wire(s));
    if (s.input_latency_ns >= 0) applied_link_ns_.add(s.input_latency_ns);
    if (s.sample_step == last_sensor_step_ + 1 && last_sensor_step_ >= 0)
      step_time_ns_.add(s.send_time_ns - last_sensor_send_ns_);
    last_sensor_step_ = s.sample_step;
    last_sensor_send_ns_ = s.send_time_ns;
  });
  take_outputs<qcar_ForceSample>(qcar_ROLE_CONTROLLER, command_reader_, [&](const qcar_ForceSample& s) {
    if (!admit(s, commands_, qcar_ROLE_CONTROLLER)) return;
    check_input_step(qcar_ROLE_CONTROLLER, s.sample_step, s.input_step);
    commands_.emplace(s.sample_step, dds::from_wire(s));
    if (s.input_latency_ns >= 0) sensor_link_ns_.add(s.input_latency_ns);  // -1: no input yet
  });
  take_outputs<qcar_ForceSample>(qcar_ROLE_ACTUATOR, applied_reader_, [&](const qcar_ForceSample& s) {
    if (!admit(s, applied_, qcar_ROLE_ACTUATOR)) return;
    check_input_step(qcar_ROLE_ACTUATOR, s.sample_step, s.input_step);
    applied_.emplace(s.sample_step, dds::from_wire(s));
    if (s.input_latency_ns >= 0) command_link_ns_.add(s.input_latency_ns);
  });
  check_statuses();
  for (const auto& [role, writer] : grant_writers_) {
    // A relay has no writer the orchestrator reads: its grant reader tells it is gone.
    const bool relay = role == qcar_ROLE_SENSOR_LINK || role == qcar_ROLE_COMMAND_LINK;
    if (dds::publication_matched(writer) < 1 && relay && running_ && !finishing_)  // also resets the status trigger
      throw RunAborted(std::string("lost the ") + dds::role_name(role) + " relay (" + dds::role_info(role).program +
                       ") at step " + std::to_string(current_step_) + ": the process died or left");
  }
  for (const auto& [role, output_reader] : producer_readers()) {
    if (dds::subscription_matched(producer_reader(role, output_reader)) < 1 && running_ && !finishing_) {
      if (last_words_from(role)) {  // it said why: its error (also at a step granted ahead), or that it left
        const Status& said = statuses_.at(role);
        if (said.state == qcar_STATE_ERROR) throw participant_error(role, said);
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
  }
}

template <typename Wire, typename Record>
void DdsTransport::take_outputs(std::int32_t producer, dds_entity_t reader, const Record& record) {
  // Another run's samples are counted as such by admit(), a stranger's as unexpected.
  if (records_from_[producer]) {
    const dds_entity_t records = records_readers_.at(producer);
    using Records = typename dds::WireType<Wire>::Records;
    dds::take_all<Records>(records, [&](const Records& batch, const dds_sample_info_t& info) {
      if (batch.run_id != run_id_)
        return void(rejected_.wrong_run += std::max<std::uint32_t>(1, batch.samples._length));
      if (!from_producer(records, info.publication_handle, producer)) return;
      for (std::uint32_t i = 0; i < batch.samples._length; ++i) record(batch.samples._buffer[i]);
    });
    return;
  }
  dds::take_all<Wire>(reader, [&](const Wire& s, const dds_sample_info_t& info) {
    if (s.run_id == run_id_ && !from_producer(reader, info.publication_handle, producer)) return;
    record(s);
  });
}

std::vector<std::pair<std::int32_t, dds_entity_t>> DdsTransport::producer_readers() const {
  return {{qcar_ROLE_PLANT, sensor_reader_}, {qcar_ROLE_CONTROLLER, command_reader_}, {qcar_ROLE_ACTUATOR, applied_reader_}};
}

dds_entity_t DdsTransport::producer_reader(std::int32_t producer, dds_entity_t output_reader) const {
  const auto it = records_from_.find(producer);
  return it != records_from_.end() && it->second ? records_readers_.at(producer) : output_reader;
}

// An output counts only when its writer belongs to the participant that
// reported READY in the producer's role (its status carries the GUID):
// participants run ahead of the rows, so a stranger's sample for a coming
// step would otherwise be taken before the real one. Others count as
// unexpected (another run's samples are wrong_run first, as everywhere).
// The answer is kept per writer.
bool DdsTransport::from_producer(dds_entity_t reader, dds_instance_handle_t writer, std::int32_t producer) {
  const auto status = statuses_.find(producer);
  const bool ok =
      producer_writers_.belongs(reader, writer, status != statuses_.end() ? status->second.info.guid : std::string());
  if (!ok) ++rejected_.unexpected;
  return ok;
}

// The orchestrator reads each output once it has granted its step: in
// lockstep the current step's or one granted ahead; in real time a late one
// for an earlier step may still come and is not used.
template <typename Wire, typename Sample>
bool DdsTransport::admit(const Wire& s, const std::map<std::int64_t, Sample>& received, std::int32_t producer) {
  const bool realtime = scenario_.run.pacing == Pacing::kRealtime;
  const std::int64_t oldest = realtime ? std::numeric_limits<std::int64_t>::min() : current_step_;
  const std::int64_t newest = realtime ? current_step_ : std::max(current_step_, granted_through_);
  if (!rejected_.admit(s.run_id == run_id_, received.count(s.sample_step) > 0, s.sample_step, oldest, newest))
    return false;
  const std::string bad = dds::first_non_finite(s);
  if (!bad.empty())
    throw ProtocolError(std::string("a sample on the ") + dds::role_name(producer) + "'s output topic for step " +
                        std::to_string(s.sample_step) + " has a non-finite value: " + bad);
  return true;
}

void DdsTransport::check_input_step(std::int32_t producer, std::int64_t step, std::int64_t input_step) {
  if (scenario_.run.pacing == Pacing::kRealtime)
    return;  // it names what was newest on the wall clock: nothing to compare with
  std::int64_t granted = step > 0 ? step - 1 : -1;  // the plant: the applied force of the advance before it
  if (producer != qcar_ROLE_PLANT) {
    auto& named = producer == qcar_ROLE_CONTROLLER ? granted_sensor_input_ : granted_command_input_;
    const auto it = named.find(step);
    if (it == named.end()) return;  // admit() has kept it to the steps granted
    granted = it->second;
    named.erase(named.begin(), std::next(it));
  }
  if (input_step == granted) return;
  const char* input = producer == qcar_ROLE_PLANT ? "applied force" : producer == qcar_ROLE_CONTROLLER
                                                                           ? "sensor sample"
                                                                           : "command";
  throw ProtocolError(std::string("the ") + dds::role_name(producer) + "'s output for step " + std::to_string(step) +
                      " carries input_step " + std::to_string(input_step) + ", but " +
                      (producer == qcar_ROLE_PLANT ? "the advance before it consumed " : "its grant named ") + input +
                      " " + std::to_string(granted) +
                      ": input_step is the step of the input consumed at this grant (for the actuator: command k, "
                      "not k - d; -1 for none), and the effective delay in summary.json is computed from it "
                      "(docs/protocol.md, \"SensorSample and ForceSample\")");
}

void DdsTransport::wait_for(const std::function<bool()>& done, double timeout_s, const std::string& what,
                            std::int64_t wake_at) {
  wait_until(done, dds_time() + static_cast<dds_duration_t>(timeout_s * 1e9), timeout_s, what, wake_at);
}

void DdsTransport::wait_until(const std::function<bool()>& done, std::int64_t deadline, double timeout_s,
                              const std::string& what, std::int64_t wake_at) {
  const dds_time_t wait_started = dds_time();
  bool flushed = false;
  for (;;) {
    collect_and_check();
    if (done()) return;
    const dds_time_t now = dds_time();
    if (now >= deadline) {
      char seconds[32];
      std::snprintf(seconds, sizeof seconds, "%.3g", timeout_s);
      throw RunAborted("timed out after " + std::string(seconds) + " s " + what);
    }
    if (wake_at > 0 && wake_at <= now) continue;  // due already: check done() again rather than block
    dds_time_t until = wake_at > 0 ? std::min<dds_time_t>(deadline, wake_at) : deadline;
    if (collecting_) until = std::min<dds_time_t>(until, now + collect_interval());
    waiter_.wait(until - now);
    // With write batching, Cyclone queues what a grant writer sends, its
    // retransmissions included, until the next flush: a grant lost on a
    // loaded machine and asked for again would wait for the next batch of
    // grants, which waits for this output. So a wait that lasts flushes.
    // (Without this, 5 of 22 runs with run.lookahead = 8 under stress-ng
    // stalled, and none with batching off; flushing at every wake-up cost
    // a third more per step.)
    if (collecting_ && dds_time() - wait_started > kFlushAfter) {
      if (!flushed) ++long_waits_;
      flushed = true;
      flush_grants();
    }
    bool triggered = false;
    dds_take_guardcondition(guard_, &triggered);
    if (terminating_signal() != 0) throw Interrupted(terminating_signal());
    // The guard is set when a child process exits; the periodic check
    // covers one that exited before the launcher was watching.
    if (on_wake_ && (triggered || dds_time() >= next_wake_check_)) {
      next_wake_check_ = dds_time() + DDS_MSECS(100);
      try {
        on_wake_();
      } catch (const Error& e) {
        throw RunAborted("at step " + std::to_string(current_step_) + ": " + e.what());
      }
    }
  }
}

void DdsTransport::grant(std::int32_t role, std::int32_t action, std::int64_t step, std::int64_t input_step) {
  qcar_StepGrant g{};
  g.run_id = run_id_;
  g.grant_step = step;
  g.sim_time_ns = step * scenario_.run.step_ns;
  g.seq_no = ++grant_seq_;
  g.send_time_ns = dds::wall_clock_ns();
  g.role = role;
  g.action = action;
  g.input_step = input_step;
  dds::check(dds_write(grant_writers_.at(role), &g), "dds_write(step grant)");
}

template <typename Sample>
Sample DdsTransport::await_output(std::map<std::int64_t, Sample>& received, const std::string& what) {
  const std::int64_t step = current_step_;
  // Usually there already: one collection takes the records of many steps,
  // and collecting again for each output cost a fifth of the run's CPU. A
  // participant's error still ends the run at its step: its output for that
  // step never comes, so we wait, and the wait collects and checks.
  if (received.count(step) == 0)
    wait_for([&] { return received.count(step) > 0; }, options_.step_timeout_s,
             "waiting for " + what + " of step " + std::to_string(step));
  const Sample s = received.at(step);
  received.erase(received.begin(), received.upper_bound(step));
  return s;
}

// Within step k (wall period P = h x scale) the plant samples at 0, the
// controller acts at P/4, the actuator at P/2 and the plant advances at 3P/4,
// each on whatever has arrived by then.
void DdsTransport::release(int phase, std::int32_t role, std::int32_t action, std::int64_t input_step) {
  const double period_ns = static_cast<double>(scenario_.run.step_ns) * scenario_.run.realtime_scale;
  const auto due = started_ns_ + static_cast<std::int64_t>((static_cast<double>(current_step_) + phase / 4.0) * period_ns);
  if (dds::wall_clock_ns() > due + static_cast<std::int64_t>(period_ns / 4)) ++overruns_;
  wait_for([&] { return dds::wall_clock_ns() >= due; }, static_cast<double>(due - dds::wall_clock_ns()) / 1e9 + 1.0,
           "waiting for the release of step " + std::to_string(current_step_), due);
  grant(role, action, current_step_, input_step);
  flush_grants();
}

void DdsTransport::schedule(const StepSchedule& sched) {
  if (scenario_.run.pacing == Pacing::kRealtime) return;  // released on the wall clock instead, step by step
  const std::int64_t k = sched.step;
  granted_sensor_input_[k] = sched.sensor_input_step;
  granted_command_input_[k] = sched.command_input_step;
  if (k == 0) grant(qcar_ROLE_PLANT, qcar_ACTION_PLANT_SAMPLE, 0, -1);
  grant(qcar_ROLE_CONTROLLER, qcar_ACTION_CONTROLLER_COMMAND, k, sched.sensor_input_step);
  grant(qcar_ROLE_ACTUATOR, qcar_ACTION_ACTUATOR_APPLY, k, sched.command_input_step);
  granted_through_ = k;
  if (sched.advance) {
    grant(qcar_ROLE_PLANT, qcar_ACTION_PLANT_ADVANCE, k, k);
    grant(qcar_ROLE_PLANT, qcar_ACTION_PLANT_SAMPLE, k + 1, -1);
    granted_through_ = k + 1;
  }
  if (++unflushed_steps_ >= grant_batch_ || !sched.advance) flush_grants();
}

// About a third of the time the participants take for a batch of grants,
// from the pace so far: they never run out of grants while we sleep.
dds_duration_t DdsTransport::collect_interval() const {
  const std::int64_t steps = std::max<std::int64_t>(current_step_, 1);
  const double step_ns = static_cast<double>(dds::wall_clock_ns() - started_ns_) / static_cast<double>(steps);
  const double interval = std::clamp(step_ns * static_cast<double>(grant_batch_) / 3.0, 20e3, 2e6);
  return current_step_ < 1 ? DDS_USECS(200) : static_cast<dds_duration_t>(interval);
}

void DdsTransport::flush_grants() {
  for (const auto& [role, writer] : grant_writers_) dds_write_flush(writer);
  unflushed_steps_ = 0;
}

SensorSample DdsTransport::plant_sample(std::int64_t step) {
  current_step_ = step;
  if (scenario_.run.pacing == Pacing::kRealtime) release(0, qcar_ROLE_PLANT, qcar_ACTION_PLANT_SAMPLE, -1);
  return await_output(sensors_, "the plant's sensor sample");
}

ForceSample DdsTransport::controller_command(const StepSchedule& step) {
  if (scenario_.run.pacing == Pacing::kRealtime)
    release(1, qcar_ROLE_CONTROLLER, qcar_ACTION_CONTROLLER_COMMAND, step.sensor_input_step);
  return await_output(commands_, "the controller's command");
}

ForceSample DdsTransport::actuator_apply(const StepSchedule& step) {
  if (scenario_.run.pacing == Pacing::kRealtime)
    release(2, qcar_ROLE_ACTUATOR, qcar_ACTION_ACTUATOR_APPLY, step.command_input_step);
  ForceSample applied = await_output(applied_, "the actuator's applied force");
  last_row_ns_ = dds::wall_clock_ns();  // the row is complete
  return applied;
}

void DdsTransport::plant_advance(const ForceSample&) {
  // Not awaited: the next sensor sample can only follow the advance.
  if (scenario_.run.pacing == Pacing::kRealtime) release(3, qcar_ROLE_PLANT, qcar_ACTION_PLANT_ADVANCE, kNewestArrived);
}

void DdsTransport::finish() {
  finished_ns_ = dds::wall_clock_ns();
  finishing_ = true;
  for (std::int32_t role : roles_) grant(role, qcar_ACTION_END, current_step_ + 1, -1);
  flush_grants();
  const auto all_exited = [&] {
    for (std::int32_t role : roles_) {
      const auto it = statuses_.find(role);
      if (it == statuses_.end() || (it->second.state != qcar_STATE_EXITING && it->second.state != qcar_STATE_ERROR))
        return false;
    }
    return true;
  };
  wait_for(all_exited, options_.step_timeout_s, "waiting for the participants to exit");
}

DistributedReport DdsTransport::report(std::int64_t rows) const {
  DistributedReport r;
  r.run_name = options_.run_name;
  r.run_id = run_id_;
  for (std::int32_t role : roles_) {
    const auto it = statuses_.find(role);
    if (it == statuses_.end()) continue;
    r.participants.push_back(it->second.info);
    for (const ProducerRecords& p : kProducers) {
      if (p.role != role) continue;
      const auto batched = records_from_.find(role);
      const bool from_records = batched != records_from_.end() && batched->second;
      r.participants.back().recorded_from =
          from_records ? dds::role_info(role).records_topic : dds::connection_from(role).topic;
    }
  }
  r.long_waits = long_waits_;
  r.link_latency = {{"sensor", sensor_link_ns_.stats()},
                    {"command", command_link_ns_.stats()},
                    {"applied", applied_link_ns_.stats()}};
  // The steps' time: up to the last complete row, not the analysis after it.
  const std::int64_t end = last_row_ns_ > 0 ? last_row_ns_ : finished_ns_ > 0 ? finished_ns_ : dds::wall_clock_ns();
  r.wall_time_s = started_ns_ > 0 ? static_cast<double>(end - started_ns_) / 1e9 : 0.0;
  r.wall_time_per_step_us = rows > 0 ? r.wall_time_s * 1e6 / static_cast<double>(rows) : 0.0;
  r.start_up_s = may_start_ns_ > 0 ? static_cast<double>(may_start_ns_ - joined_domain_ns_) / 1e9 : 0.0;
  if (scenario_.run.pacing != Pacing::kRealtime) r.step_time = step_time_ns_.stats();
  r.realtime = scenario_.run.pacing == Pacing::kRealtime;
  r.overruns = overruns_;
  r.rejected = rejected_;
  return r;
}

}  // namespace qcar::orchestrator
