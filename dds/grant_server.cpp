#include "dds/grant_server.hpp"

#include <algorithm>
#include <cstdio>
#include <mutex>
#include <string>

#include "common/errors.hpp"
#include "dds/config.hpp"
#include "dds/entities.hpp"
#include "dds/wire.hpp"

namespace qcar::dds {
namespace {

// Sets, and on leaving removes, the data-available listener of readers;
// removing one waits for a callback in progress.
class ListenerScope {
 public:
  ListenerScope(void* node, dds_on_data_available_fn callback, std::vector<dds_entity_t> readers)
      : readers_(std::move(readers)) {
    dds_listener_t* listener = dds_create_listener(node);
    dds_lset_data_available(listener, callback);
    for (dds_entity_t r : readers_) check(dds_set_listener(r, listener), "dds_set_listener");
    dds_delete_listener(listener);
  }
  ~ListenerScope() {
    for (dds_entity_t r : readers_) dds_set_listener(r, nullptr);
  }
  ListenerScope(const ListenerScope&) = delete;
  ListenerScope& operator=(const ListenerScope&) = delete;

 private:
  std::vector<dds_entity_t> readers_;
};

}  // namespace

void GrantCursors::add(const qcar_StepGrant& grant) {
  grants_.push_back(grant);
  if (grant.action != qcar_ACTION_END) granted_through_ = std::max(granted_through_, grant.grant_step);
}

const qcar_StepGrant* GrantCursors::held(std::int64_t step) const {
  const std::int64_t index = step - first_held_step_;
  if (index < 0 || index >= static_cast<std::int64_t>(grants_.size())) return nullptr;
  const qcar_StepGrant& g = grants_[static_cast<std::size_t>(index)];
  return g.action == qcar_ACTION_END ? nullptr : &g;
}

// By position: a grant out of order (or after a gap) is still offered for
// the step it stands at, and the node's check of its step reports it.
const qcar_StepGrant* GrantCursors::next_to_consume() const { return held(consumed_through_ + 1); }

const qcar_StepGrant* GrantCursors::next_to_publish() const {
  const qcar_StepGrant* g = held(published_through_ + 1);
  return g != nullptr && g->grant_step - lead_ <= consumed_through_ ? g : nullptr;
}

void GrantCursors::published(std::int64_t step) {
  published_through_ = step;
  if (consumed_through_ < step) ++published_ahead_;
}

bool GrantCursors::drop_done_and_reach_end() {
  while (!grants_.empty() && grants_.front().action != qcar_ACTION_END &&
         grants_.front().grant_step <= std::min(consumed_through_, published_through_))
    pop_front();
  return !grants_.empty() && grants_.front().action == qcar_ACTION_END;
}

bool GrantCursors::holds_grant_after(std::int64_t step) const {
  return std::any_of(grants_.begin(), grants_.end(),
                     [&](const qcar_StepGrant& g) { return g.action != qcar_ACTION_END && g.grant_step > step; });
}

void ParkedWrites::write_or_park(Write write) {
  const dds_return_t rc = queue_.empty() ? write() : DDS_RETCODE_TIMEOUT;
  if (rc == DDS_RETCODE_TIMEOUT) {
    queue_.push_back(std::move(write));
    ++parked_;
  } else {
    check(rc, "dds_write");
  }
}

bool ParkedWrites::retry() {
  while (!queue_.empty()) {
    const dds_return_t rc = queue_.front()();
    if (rc == DDS_RETCODE_TIMEOUT) return false;
    check(rc, "dds_write");
    queue_.pop_front();
  }
  return true;
}

bool records_due(std::int64_t oldest_buffered, std::int64_t granted_through, std::int64_t lookahead_steps,
                 std::int64_t last_step) {
  return oldest_buffered + (lookahead_steps + 1) / 2 <= granted_through || granted_through >= last_step;
}

GrantServer::GrantServer(std::int32_t role, const NodeOptions& options) : Participant(role, options) {
  for (const graph::Stage& stage : graph::stages())
    if (stage.role == role_) stages_.push_back(stage);
}

void GrantServer::prepare_ports(std::int64_t pipeline_lead) {
  input_ = input_port(role_, *scenario_);
  output_port_ = output_port(role_, *scenario_);
  ahead_ = ahead_port(role_, *scenario_).value_or(AheadPort{});
  previews_.configure(scenario_->run.pacing == Pacing::kRealtime, ahead_.horizon_steps);
  if (ahead_.publishes || ahead_.reads) {
    const dds_entity_t topic = partition_.topic(WireType<qcar_RoadPreview>::descriptor(), ahead_.topic);
    if (ahead_.publishes) {
      preview_writer_ = partition_.writer(topic, nonblocking_lockstep_qos().get());  // written as the output
      watch_writer(preview_writer_);
    }
    if (ahead_.reads) {
      preview_reader_ = partition_.reader(topic, lockstep_qos().get());
      waiter_.attach_data(preview_reader_);
      watch_reader(preview_reader_);
    }
  }
  ideal_links_ = scenario_->network.sensor.ideal() && scenario_->network.command.ideal();
  cursors_.set_lead(pipeline_lead);
  // On the wall clock the receiver delays what it takes, unless a qcar-link
  // relay carries the link and delays it (the same rule).
  if (input_.link != nullptr && scenario_->run.pacing == Pacing::kRealtime &&
      !relayed(connection_into(role_), *scenario_))
    wall_link_.emplace(*input_.link, scenario_->run.step_ns);
}

std::string GrantServer::unmatched() {
  const bool records = records_writer_ > 0;
  const bool orchestrator_reads = output_port_.read_by_orchestrator && !records;
  const char* output_topic = connection_from(role_).topic;
  const std::string consumer = role_info(output_port_.consumer).program;
  const std::string producer = role_info(input_.producer).program;
  // An old secure PKI: permissions decide who may match, and only the
  // orchestrator's identity is known (from the run configuration). It
  // also has a reader on our output topic while the run starts, to watch
  // our writer: that one must not pass for the consumer's.
  if (!knows_identities()) {
    if (!reaches_one_besides(output_writer_, orchestrator_key_)) return consumer + " to read our " + output_topic;
    if (orchestrator_reads && !reaches_all(output_writer_, {orchestrator_key_}))
      return std::string("the orchestrator to read our ") + output_topic;
    if (!reaches_all(status_writer_, {orchestrator_key_})) return "the orchestrator to read our status";
    if (records && !reaches_all(records_writer_, {orchestrator_key_}))
      return std::string("the orchestrator to read our ") + role_info(role_).records_topic;
    if (subscription_matched(input_reader_) < 1) return "a writer of our input " + std::string(input_.topic);
    if (ahead_.publishes && publication_matched(preview_writer_) < 1) return "a reader of our road preview";
    if (ahead_.reads && subscription_matched(preview_reader_) < 1) return "a writer of the road preview";
    return "";
  }
  // Each peer() takes the statuses that have come: once per check is enough.
  const std::string consumer_guid = peer(output_port_.consumer);
  const std::string producer_guid = peer(input_.producer);
  if (!reaches_all(output_writer_, {consumer_guid})) return consumer + " to read our " + output_topic;
  if (orchestrator_reads && !reaches_all(output_writer_, {orchestrator_key_}))
    return std::string("the orchestrator to read our ") + output_topic;
  if (!reaches_all(status_writer_, {orchestrator_key_})) return "the orchestrator to read our status";
  if (records && !reaches_all(records_writer_, {orchestrator_key_}))
    return std::string("the orchestrator to read our ") + role_info(role_).records_topic;
  // Blocks to the consumer (decide_blocks()) need our records writer to reach it.
  const bool blocks_out =
      records && scenario_->run.block > 1 && readers_without(output_writer_, kBlocksUserData).empty();
  if (blocks_out && !reaches_all(records_writer_, {consumer_guid}))
    return consumer + " to read our blocks on " + role_info(role_).records_topic;
  if (!hears_writer(input_reader_, producer_guid)) return producer + "'s writer of our input " + input_.topic;
  // A producer that records in batches (its writer says so) may send us
  // blocks: our block reader must know its records writer before it writes.
  if (block_reader_ > 0 && hears_writer(input_reader_, producer_guid, kRecordsUserData) &&
      !hears_writer(block_reader_, producer_guid))
    return producer + "'s writer of blocks on " + role_info(input_.producer).records_topic;
  // Likewise our grants: an orchestrator that may send them in blocks says
  // so on its grant writer.
  if (grant_blocks_reader_ > 0 && hears_writer(grant_reader_, orchestrator_key_, kGrantBlocksUserData) &&
      !hears_writer(grant_blocks_reader_, orchestrator_key_))
    return std::string("the orchestrator's writer of grant blocks on ") + role_info(role_).grant_blocks_topic;
  if (ahead_.publishes && !reaches_all(preview_writer_, {peer(ahead_.peer)}))
    return std::string(role_info(ahead_.peer).program) + " to read our road preview";
  if (ahead_.reads && !hears_writer(preview_reader_, peer(ahead_.peer)))
    return std::string(role_info(ahead_.peer).program) + "'s writer of the road preview";
  return "";
}

std::vector<dds_entity_t> GrantServer::listened_readers() const {
  std::vector<dds_entity_t> readers = {grant_reader_, input_reader_};
  if (grant_blocks_reader_ > 0) readers.push_back(grant_blocks_reader_);
  if (block_reader_ > 0) readers.push_back(block_reader_);
  if (ahead_.reads) readers.push_back(preview_reader_);
  return readers;
}

void GrantServer::decide_blocks() {
  // Our outputs go in blocks only where every reader of our output topic
  // reads them (its user data says so): an observer or a participant of
  // its own that reads only per-step samples gets every one.
  const bool may = records_writer_ > 0 && knows_identities() && scenario_->run.block > 1;
  readers_without_blocks_ = may ? readers_without(output_writer_, kBlocksUserData) : std::vector<std::string>{};
  sends_blocks_ = may && readers_without_blocks_.empty() &&
                  reaches_all(records_writer_, {orchestrator_key_, peer(output_port_.consumer)});
}

void GrantServer::await_matches() {
  const dds_time_t deadline = dds_time() + static_cast<dds_duration_t>(options_.config_timeout_s * 1e9);
  for (std::string what = unmatched(); !what.empty(); what = unmatched()) {
    announce_waiting_for(what);  // the orchestrator names it if the start times out
    wait_until(deadline, ("waiting for " + what).c_str());
  }
  {
    const std::lock_guard<std::mutex> lock(state_mutex_);  // the listeners read it (a recheck runs beside them)
    decide_blocks();
  }
  if (!readers_without_blocks_.empty())
    log("sends each output on its own, not in blocks of %lld steps: %zu reader(s) of %s read no blocks (participant "
        "%s%s; docs/protocol.md, \"Blocks\")",
        static_cast<long long>(scenario_->run.block), readers_without_blocks_.size(), connection_from(role_).topic,
        readers_without_blocks_.front().c_str(), readers_without_blocks_.size() > 1 ? ", ..." : "");
}

void GrantServer::take_grants() {
  const auto add = [&](const qcar_StepGrant& g) {
    if (g.run_id != run_id_ || g.role != role_) return;
    check_aborted(g);
    cursors_.add(g);
  };
  take_all<qcar_StepGrant>(grant_reader_, [&](const qcar_StepGrant& g, const dds_sample_info_t&) { add(g); });
  // An orchestrator sends a role's grants one way for the whole run: the
  // blocks keep their order, as the single grants do.
  if (grant_blocks_reader_ <= 0) return;
  take_all<qcar_StepGrants>(grant_blocks_reader_, [&](const qcar_StepGrants& b, const dds_sample_info_t&) {
    if (b.run_id != run_id_) return;
    ++grant_blocks_;
    for (uint32_t i = 0; i < b.grants._length; ++i) add(b.grants._buffer[i]);
  });
}

std::optional<std::int64_t> GrantServer::arrival(std::int64_t now) {
  if (!wall_link_) return now;
  const std::optional<std::int64_t> delay_ns = wall_link_->draw_wall_clock_delay_ns(scenario_->run.realtime_scale);
  if (!delay_ns) return std::nullopt;
  return now + *delay_ns;
}

bool GrantServer::from_producer(dds_instance_handle_t writer) {
  return written_by(input_reader_, writer, input_.producer, input_writers_);
}

bool GrantServer::from_producer_blocks(dds_instance_handle_t writer) {
  return written_by(block_reader_, writer, input_.producer, block_writers_);
}

bool GrantServer::written_by(dds_entity_t reader, dds_instance_handle_t writer, std::int32_t role,
                             WriterVerdicts& verdicts) {
  if (!knows_identities()) return true;  // as unmatched(): permissions decide who writes
  return verdicts.belongs(reader, writer, peer(role));
}

const graph::Stage* GrantServer::stage_for(std::int32_t action) const {
  for (const graph::Stage& stage : stages_)
    if (stage.action == action) return &stage;
  return nullptr;
}

bool GrantServer::consumes(std::int32_t action) const {
  const graph::Stage* stage = stage_for(action);
  return stage != nullptr && stage->input >= 0;
}

void GrantServer::check_grant(const qcar_StepGrant& g, std::int64_t expected) const {
  if (stage_for(g.action) == nullptr)
    throw ProtocolError("step grant with action " + std::to_string(g.action) + ", which the " + role_name(role_) +
                        " does not perform");
  if (expected == 0 && g.grant_step > 0)  // a run that had started: its role is another participant's
    throw InputError("joined run '" + options_.run_name + "' at step " + std::to_string(g.grant_step) +
                     ", after it had started: its " + role_name(role_) +
                     " is another participant's (a run takes one per role, and none joins a running run)");
  if (g.grant_step != expected)
    throw ProtocolError("step grant for step " + std::to_string(g.grant_step) + " (action " + std::to_string(g.action) +
                        ") out of order: expected step " + std::to_string(expected));
}

// At most as far ahead as the producer can be: it samples up to
// run.lookahead + 1 steps ahead of us, and sends P steps further.
void GrantServer::drain_previews() {
  const std::int64_t now = wall_clock_ns();
  // On the wall clock a step's preview may come late: it stays usable until its step.
  const bool realtime = scenario_->run.pacing == Pacing::kRealtime;
  const std::int64_t oldest = realtime ? last_step_ + 1 : previews_.handed_on_through() + 1;
  const std::int64_t ahead = realtime ? scenario_->run.steps() : last_step_ + 2 + scenario_->run.lookahead_steps;
  const std::int64_t newest = ahead + ahead_.horizon_steps;
  take_all<qcar_RoadPreview>(preview_reader_, [&](const qcar_RoadPreview& s, const dds_sample_info_t& info) {
    if (s.run_id == run_id_ && !written_by(preview_reader_, info.publication_handle, ahead_.peer, preview_writers_))
      return void(++rejected_.unexpected);
    if (!rejected_.admit(s.run_id == run_id_, previews_.has(s.sample_step), s.sample_step, oldest, newest)) return;
    require_finite(s, "a received road preview");
    // In real time it crosses our input link's wall-clock model, as the inputs do.
    if (const auto at = arrival(now)) previews_.add(s.sample_step, from_wire(s), *at);
  });
}

void GrantServer::publish_previews(const std::vector<RoadPreviewSample>& previews) {
  for (const RoadPreviewSample& p : previews) {
    qcar_RoadPreview w{};
    to_wire(p, w);
    w.run_id = run_id_;
    require_finite(w, "its road preview");
    w.seq_no = ++preview_seq_;
    w.send_time_ns = wall_clock_ns();
    write_or_park(preview_writer_, w);
  }
}

dds_duration_t GrantServer::grant_timeout() const {
  return static_cast<dds_duration_t>(options_.grant_timeout_s * 1e9);
}

void GrantServer::serve() {
  const std::vector<dds_entity_t> readers = listened_readers();
  for (dds_entity_t r : readers) waiter_.detach_data(r);
  {
    const std::lock_guard<std::mutex> lock(state_mutex_);
    last_activity_ = dds_time();
  }
  const ListenerScope listening(this, &GrantServer::on_data_available, readers);
  on_data_available(0, this);  // what arrived before the listeners
  for (;;) {
    dds_time_t deadline = 0;
    bool recheck = false, parked = false, unparked = false, timing = false;
    int64_t last = -1;
    {
      const std::lock_guard<std::mutex> lock(state_mutex_);
      if (sends_blocks_) flush_stalled_block();
      timing = timing_block_ = sends_blocks_ && holds_block();
      if (failure_) {
        send_records_now();  // the rows before the failure are the orchestrator's to record
        std::rethrow_exception(failure_);
      }
      if (ended_) {
        send_records_now();
        return;
      }
      deadline = last_activity_ + grant_timeout();
      recheck = recheck_matches_;
      last = last_step_;
      if (!parked_.empty()) {
        unparked = parked_.retry();
        parked = !unparked;
        if (unparked) last_activity_ = dds_time();
      }
    }
    if (unparked) {  // carry on with the grants that waited behind it
      on_data_available(0, this);
      continue;
    }
    if (parked) {  // the readers have not acknowledged enough yet: retry shortly
      if (dds_time() >= deadline) {
        char what[160];
        std::snprintf(what, sizeof what,
                      "could not publish the output of step %lld for %.3g s: its readers do not acknowledge",
                      static_cast<long long>(last), options_.grant_timeout_s);
        throw RunAborted(what);
      }
      wake_by(std::min<dds_time_t>(deadline, dds_time() + DDS_MSECS(1)));
      continue;
    }
    if (recheck) {
      await_matches();  // here, not in the listener: matching needs the receive thread
      {
        const std::lock_guard<std::mutex> lock(state_mutex_);
        recheck_matches_ = false;
        matches_rechecked_ = true;
      }
      on_data_available(0, this);
      continue;
    }
    if (dds_time() >= deadline) {
      char what[96];
      std::snprintf(what, sizeof what, "after %.3g s without a step grant (last step %lld)",
                    options_.grant_timeout_s, static_cast<long long>(last));
      throw RunAborted(what);
    }
    wake_by(timing ? std::min<dds_time_t>(deadline, dds_time() + kBlockStallNs) : deadline);
  }
}

void GrantServer::on_data_available(dds_entity_t, void* arg) {
  GrantServer& node = *static_cast<GrantServer*>(arg);
  const std::lock_guard<std::mutex> lock(node.state_mutex_);
  if (node.failure_ || node.ended_) return;
  try {
    node.act_while_ready();
    node.send_records_if_due();
  } catch (...) {
    node.failure_ = std::current_exception();
  }
  // A write parked here is the node thread's to retry: wake it, or it sleeps
  // to the next grant, and after the last one to the grant timeout. Part of
  // a block left held: it starts timing the stall.
  if (node.failure_ || node.ended_ || !node.parked_.empty() ||
      (!node.timing_block_ && node.sends_blocks_ && node.holds_block()))
    dds_set_guardcondition(node.guard_, true);
}

bool GrantServer::may_write() {
  if (!matches_rechecked_) {
    if (!unmatched().empty()) {
      recheck_matches_ = true;
      dds_set_guardcondition(guard_, true);
      return false;
    }
    decide_blocks();  // as the matches are now
  }
  matches_rechecked_ = true;
  return true;
}

}  // namespace qcar::dds
