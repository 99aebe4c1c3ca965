#include "orchestrator/dds_transport.hpp"

#include <cmath>
#include <cstdio>
#include <cstring>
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
  config_writer_ = partition_.writer(config_topic, dds::run_config_writer_qos().get());
  // Sees our own configuration too, and any other orchestrator's under our
  // run name. Optional like the progress writer: a secure run whose PKI
  // predates it goes on without the check (its permissions keep strangers out).
  config_reader_ = partition_.optional_reader(config_topic, dds::run_config_qos().get(), [](const char* why) {
    std::fprintf(stderr,
                 "qcar: warning: cannot read qcar_run_config (%s), so another orchestrator under this run name "
                 "goes unnoticed; in secure mode, run deploy/security/make-pki.sh DIR again\n",
                 why);
  });
  for (std::int32_t role : roles_) {
    // Grants in blocks (docs/protocol.md, "Blocks"), said by the grant writer's user
    // data; optional: a PKI that predates the topic grants one step at a time.
    const char* blocks_topic = dds::role_info(role).grant_blocks_topic;
    dds::Qos grant_qos = dds::lockstep_qos();
    if (scenario_.run.block > 1 && *blocks_topic != '\0') {
      try {
        grant_blocks_writers_[role] =
            partition_.optional_writer(&qcar_StepGrants_desc, blocks_topic, lockstep.get(), [](const char*) {});
      } catch (const dds::DdsError&) {
      }
      if (grant_blocks_writers_[role] > 0)
        dds_qset_userdata(grant_qos.get(), dds::kGrantBlocksUserData, std::strlen(dds::kGrantBlocksUserData));
    }
    grant_writers_[role] =
        partition_.writer(partition_.topic(&qcar_StepGrant_desc, dds::role_info(role).grant_topic), grant_qos.get());
  }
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
  // A reader of each stage's output, and of its producer's records (optional:
  // a secure run whose PKI predates them records every output on its own).
  const std::vector<graph::Stage>& stages = graph::stages();
  for (std::size_t i = 0; i < stages.size(); ++i) granted_input_.emplace_back(&step_nodes_);
  collected_.reserve(stages.size());  // a copy would allocate its map from the heap
  link_ns_.resize(graph::connections().size());
  for (std::size_t i = 0; i < stages.size(); ++i) {
    if (stages[i].output < 0) continue;
    const graph::Connection& connection = graph::connections()[static_cast<std::size_t>(stages[i].output)];
    Collected c(&step_nodes_);
    c.producer = stages[i].role;
    c.connection = &connection;
    c.what = std::string("the ") + dds::role_name(c.producer) + "'s " + connection.sample;
    c.opens_row = i == 0;
    // The stage whose grant named its input: its own, or its role's stage before it.
    for (std::size_t back = 0; back < stages.size() && c.input_stage < 0; ++back) {
      const std::size_t j = (i + stages.size() - back) % stages.size();
      if (stages[j].role != c.producer || stages[j].input < 0) continue;
      c.input_stage = static_cast<int>(j);
      c.input_of_step_before = j > i;
      c.input_connection = stages[j].input;
    }
    dds::with_wire_type(connection.kind, [&](auto wire) {
      using Wire = decltype(wire);
      dds_entity_t records = -1;
      if (*dds::role_info(c.producer).records_topic != '\0') {
        try {
          records = partition_.optional_reader(
              partition_.topic(dds::WireType<Wire>::records_descriptor(), dds::role_info(c.producer).records_topic),
              lockstep.get(), [](const char*) {});
        } catch (const dds::DdsError&) {
        }
      }
      records_readers_[c.producer] = records;
      if (records > 0) waiter_.attach_status(records, DDS_SUBSCRIPTION_MATCHED_STATUS);
      // Reading the records, we read blocks too: our reader on the output
      // topic must not keep the producer from sending them.
      const dds::Qos output_qos = dds::lockstep_qos();
      if (records > 0) dds_qset_userdata(output_qos.get(), dds::kBlocksUserData, std::strlen(dds::kBlocksUserData));
      c.reader =
          partition_.reader(partition_.topic(dds::WireType<Wire>::descriptor(), connection.topic), output_qos.get());
    });
    if (!stages[i].between_rows) last_row_stage_ = i;
    collected_.push_back(std::move(c));
  }
  if (config_reader_ > 0) waiter_.attach_data(config_reader_);
  waiter_.attach_data(status_reader_);
  for (const Collected& c : collected_) {
    waiter_.attach_data(c.reader);
    waiter_.attach_status(c.reader, DDS_SUBSCRIPTION_MATCHED_STATUS);
  }
  for (const auto& [role, writer] : grant_writers_) waiter_.attach_status(writer, DDS_PUBLICATION_MATCHED_STATUS);
  waiter_.attach_guard(guard_);
}

DdsTransport::~DdsTransport() = default;

void DdsTransport::collect_and_check() {
  check_name_clash();
  take_statuses();
  for (Collected& c : collected_)
    dds::with_wire_type(c.connection->kind, [&](auto wire) {
      using Wire = decltype(wire);
      take_outputs<Wire>(c.producer, c.reader, [&](const Wire& sample) { record_output(c, sample); });
    });
  check_statuses();
  for (const auto& [role, writer] : grant_writers_) {
    // A relay has no writer the orchestrator reads: its grant reader tells it is gone.
    const bool relay = std::any_of(graph::connections().begin(), graph::connections().end(),
                                   [role = role](const graph::Connection& c) { return c.relay == role; });
    if (dds::publication_matched(writer) < 1 && relay && running_ && !finishing_)  // also resets the status trigger
      throw RunAborted(std::string("lost the ") + dds::role_name(role) + " relay (" + dds::role_info(role).program +
                       ") at step " + std::to_string(current_step_) + ": the process died or left");
  }
  for (const Collected& c : collected_)
    if (dds::subscription_matched(producer_reader(c.producer, c.reader)) < 1 && running_ && !finishing_)
      check_producer_gone(c.producer);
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

template <typename Wire>
void DdsTransport::record_output(Collected& c, const Wire& s) {
  if (!admit(s, c.received, c.producer)) return;
  check_input_step(c, s.sample_step, s.input_step);
  c.received.emplace(s.sample_step, dds::from_wire(s));
  if (s.input_latency_ns >= 0 && c.input_connection >= 0)  // -1: no input yet
    link_ns_[static_cast<std::size_t>(c.input_connection)].add(s.input_latency_ns);
  if (!c.opens_row) return;
  if (s.sample_step == last_opening_step_ + 1 && last_opening_step_ >= 0)
    step_time_ns_.add(s.send_time_ns - last_opening_send_ns_);
  last_opening_step_ = s.sample_step;
  last_opening_send_ns_ = s.send_time_ns;
}

DdsTransport::Collected& DdsTransport::collected_from(int connection) {
  for (Collected& c : collected_)
    if (c.connection == &graph::connections()[static_cast<std::size_t>(connection)]) return c;
  throw Error("no stage outputs on connection " + std::to_string(connection));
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
bool DdsTransport::admit(const Wire& s, const StepMap<Sample>& received, std::int32_t producer) {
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

void DdsTransport::check_input_step(const Collected& c, std::int64_t step, std::int64_t input_step) {
  if (scenario_.run.pacing == Pacing::kRealtime)
    return;  // it names what was newest on the wall clock: nothing to compare with
  std::int64_t granted = -1;
  const std::int64_t at = c.input_of_step_before ? step - 1 : step;
  if (c.input_stage >= 0 && at >= 0) {
    auto& named = granted_input_[static_cast<std::size_t>(c.input_stage)];
    const auto it = named.find(at);
    if (it == named.end()) return;  // admit() has kept it to the steps granted
    granted = it->second;
    named.erase(named.begin(), std::next(it));
  }
  if (input_step == granted) return;
  const char* input =
      c.input_connection >= 0 ? graph::connections()[static_cast<std::size_t>(c.input_connection)].sample : "input";
  throw ProtocolError(std::string("the ") + dds::role_name(c.producer) + "'s output for step " + std::to_string(step) +
                      " carries input_step " + std::to_string(input_step) + ", but " +
                      (c.input_of_step_before ? "its grant before it named " : "its grant named ") + input + " " +
                      std::to_string(granted) +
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
  const auto blocked = pending_grants_.find(role);
  if (blocked != pending_grants_.end()) return blocked->second.push_back(g);  // sent by flush_grants()
  dds::check(dds_write(grant_writers_.at(role), &g), "dds_write(step grant)");
}

StageSample DdsTransport::await_output(StepMap<StageSample>& received, const std::string& what) {
  const std::int64_t step = current_step_;
  // Usually there already: one collection takes the records of many steps,
  // and collecting again for each output cost a fifth of the run's CPU. A
  // participant's error still ends the run at its step: its output for that
  // step never comes, so we wait, and the wait collects and checks.
  if (received.count(step) == 0)
    wait_for([&] { return received.count(step) > 0; }, options_.step_timeout_s,
             "waiting for " + what + " of step " + std::to_string(step));
  const StageSample s = received.at(step);
  received.erase(received.begin(), received.upper_bound(step));
  return s;
}

// Within step k (wall period P = h x scale) stage i of n is released at
// i P / n (the plant samples at 0, the controller acts at P/4, the actuator
// at P/2 and the plant advances at 3P/4), each on whatever has arrived by then.
void DdsTransport::release(std::size_t stage, std::int64_t input_step) {
  const double period_ns = static_cast<double>(scenario_.run.step_ns) * scenario_.run.realtime_scale;
  const double phase = static_cast<double>(stage) / static_cast<double>(graph::stages().size());
  const auto due = started_ns_ + static_cast<std::int64_t>((static_cast<double>(current_step_) + phase) * period_ns);
  if (dds::wall_clock_ns() > due + static_cast<std::int64_t>(period_ns / 4)) ++overruns_;
  wait_for([&] { return dds::wall_clock_ns() >= due; }, static_cast<double>(due - dds::wall_clock_ns()) / 1e9 + 1.0,
           "waiting for the release of step " + std::to_string(current_step_), due);
  const graph::Stage& s = graph::stages()[stage];
  grant(s.role, s.action, current_step_, input_step);
  flush_grants();
}

void DdsTransport::schedule(const StepSchedule& sched) {
  if (scenario_.run.pacing == Pacing::kRealtime) return;  // released on the wall clock instead, step by step
  const std::int64_t k = sched.step;
  const std::vector<graph::Stage>& stages = graph::stages();
  for (std::size_t i = 0; i < stages.size(); ++i)
    if (stages[i].input >= 0) granted_input_[i][k] = sched.input_steps[i];
  // Stage 0 opens a row: the plant samples k + 1 once it has advanced k.
  if (k == 0) grant(stages[0].role, stages[0].action, 0, sched.input_steps[0]);
  for (std::size_t i = 1; i < stages.size(); ++i)
    if (sched.advance || !stages[i].between_rows) grant(stages[i].role, stages[i].action, k, sched.input_steps[i]);
  granted_through_ = k;
  if (sched.advance) {
    grant(stages[0].role, stages[0].action, k + 1, -1);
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
  for (auto& [role, grants] : pending_grants_) {
    const dds_entity_t writer = grant_blocks_writers_.at(role);
    for (std::size_t from = 0; from < grants.size(); from += dds::kMaxGrantBlock) {
      qcar_StepGrants b{};
      b.run_id = run_id_;
      b.seq_no = ++grant_blocks_seq_;
      b.send_time_ns = dds::wall_clock_ns();
      const std::size_t n = std::min(dds::kMaxGrantBlock, grants.size() - from);
      b.grants._maximum = b.grants._length = static_cast<uint32_t>(n);
      b.grants._buffer = grants.data() + from;
      b.grants._release = false;
      dds::check(dds_write(writer, &b), "dds_write(step grants)");
    }
    grants.clear();
    dds_write_flush(writer);
  }
  for (const auto& [role, writer] : grant_writers_) dds_write_flush(writer);
  unflushed_steps_ = 0;
}

StageSample DdsTransport::act(std::size_t index, const StepSchedule& step) {
  const graph::Stage& stage = graph::stages()[index];
  if (index == 0) current_step_ = step.step;
  if (scenario_.run.pacing == Pacing::kRealtime) release(index, step.input_steps[index]);
  // A stage without output is not awaited: the next row's first output can only follow it.
  if (stage.output < 0) return {};
  Collected& c = collected_from(stage.output);
  StageSample output = await_output(c.received, c.what);
  if (index == last_row_stage_) last_row_ns_ = dds::wall_clock_ns();  // the row is complete
  return output;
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
  exited_ns_ = dds::wall_clock_ns();
}

}  // namespace qcar::orchestrator
