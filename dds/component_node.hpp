// The one DDS node that serves every component's binding (dds/binding.hpp),
// with its wire types: the input buffer by step (InputBuffer), the outputs
// kept for the orchestrator and sent in blocks (RecordsBatcher), and the node
// (ComponentNode) over what needs no wire type (dds/grant_server.hpp). It
// knows no role: what differs is the binding's (a relay's: relay_node.hpp).
// A component acts on step grants, each on the input sample the grant names
// (the delivery schedule), until ACTION_END, and exits with an error when the
// orchestrator disappears or nothing arrives within --grant-timeout.
#pragma once

#include <cstdint>
#include <cstring>
#include <map>
#include <memory>
#include <memory_resource>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "common/errors.hpp"
#include "common/samples.hpp"
#include "dds/binding.hpp"
#include "dds/entities.hpp"
#include "dds/grant_server.hpp"
#include "dds/wire.hpp"

namespace qcar::dds {

// A component's input samples, buffered by step until a grant names one
// (the delivery schedule): the sample a grant names, the equilibrium (-1),
// or in real time the newest that has arrived by now. A sample already
// handed on is held for the steps that name it again (a held sample), even
// after it left the buffer.
template <typename Wire>
class InputBuffer {
 public:
  // retention_steps: how long a sample stays deliverable fresh (the link's
  // longest delay in steps, plus one); hold_on_missing: in real time,
  // whether a step with no new sample keeps the last one.
  void configure(std::int64_t retention_steps, bool hold_on_missing) {
    retention_steps_ = retention_steps;
    hold_on_missing_ = hold_on_missing;
  }
  std::int64_t retention_steps() const { return retention_steps_; }

  // Whether step `step` is buffered already or is the held one (a repeat).
  bool has(std::int64_t step) const { return samples_.count(step) > 0 || step == held_step_; }
  // Whether a grant naming `input_step` can be served now.
  bool ready_for(std::int64_t input_step) const {
    return input_step < 0 || input_step == held_step_ || samples_.count(input_step) > 0;
  }

  // A received sample, its send-to-receive latency and when it counts as
  // arrived (later than now by an injected wall-clock delay).
  void add(const Wire& sample, std::int64_t latency_ns, std::int64_t available_ns) {
    samples_[sample.sample_step] = {sample, latency_ns, available_ns};
  }

  // The sample that grant `grant_step` names: -1 is zero (the equilibrium);
  // kNewestArrived (real time) is the newest that has arrived by `now_ns`.
  // ProtocolError for a step never received.
  Delivered<Wire> take(std::int64_t grant_step, std::int64_t input_step, std::int64_t now_ns) {
    // Samples older than the link's longest delay can no longer be delivered fresh.
    samples_.erase(samples_.begin(), samples_.lower_bound(grant_step - retention_steps_));
    if (input_step == kNewestArrived) {
      auto newest = samples_.end();
      for (auto it = samples_.begin(); it != samples_.end() && it->first <= grant_step; ++it)
        if (it->second.available_ns <= now_ns) newest = it;
      if (newest != samples_.end() && newest->first > held_step_) {
        held_ = newest->second;
        held_step_ = newest->first;
      } else if (!hold_on_missing_ || held_step_ < 0) {
        return {};
      }
      return {held_.sample, held_step_, held_.latency_ns};
    }
    if (input_step < 0) return {};
    if (input_step != held_step_) {
      const auto it = samples_.find(input_step);
      if (it == samples_.end())
        throw ProtocolError("grant for step " + std::to_string(grant_step) + " names input step " +
                            std::to_string(input_step) + ", which was never received");
      held_ = it->second;
      held_step_ = input_step;
    }
    return {held_.sample, input_step, held_.latency_ns};
  }

 private:
  struct Buffered {
    Wire sample{};
    std::int64_t latency_ns = -1;   // send to receive, wall clock
    std::int64_t available_ns = 0;  // when it counts as arrived
  };
  // Recycled nodes (not copyable): a malloc and a free per step cost a tenth.
  std::pmr::unsynchronized_pool_resource nodes_;
  std::pmr::map<std::int64_t, Buffered> samples_{&nodes_};  // by step
  Buffered held_{};
  std::int64_t held_step_ = -1, retention_steps_ = 1;
  bool hold_on_missing_ = true;
};

// Records in batches and blocks (docs/protocol.md): a producer keeps each
// output for the orchestrator (and, in blocks, its consumer) and sends them
// in one records sample on its role's records topic.
template <typename OutputWire>
class RecordsBatcher {
 public:
  using RecordsWire = typename WireType<OutputWire>::Records;

  // `writer` > 0 sends batches of `batch` outputs; otherwise none is kept.
  void open(dds_entity_t writer, std::int64_t batch, std::uint64_t run_id) {
    writer_ = writer;
    batch_ = writer > 0 ? batch : 1;
    run_id_ = run_id;
  }
  bool active() const { return writer_ > 0; }
  dds_entity_t writer() const { return writer_; }
  std::int64_t batch() const { return batch_; }
  std::int64_t sent() const { return sent_; }
  bool empty() const { return outputs_.empty(); }
  std::int64_t oldest_step() const { return outputs_.front().sample_step; }
  std::int64_t newest_step() const { return outputs_.back().sample_step; }

  // Keeps one published output; true when a full batch (or, for blocks,
  // `limit` outputs) is due.
  bool add(const OutputWire& out, std::int64_t limit = 0) {
    outputs_.push_back(out);
    return static_cast<std::int64_t>(outputs_.size()) >= (limit > 0 ? limit : batch_);
  }

  // What is kept, as one write that owns its samples (it may be parked).
  // A block's samples are stamped as sent now: their latency is the
  // network's, not the time they waited for the block to fill.
  ParkedWrites::Write take(bool stamp_sent_now = false) {
    if (stamp_sent_now) {
      const std::int64_t now = wall_clock_ns();
      for (OutputWire& out : outputs_) out.send_time_ns = now;
    }
    auto samples = std::make_shared<const std::vector<OutputWire>>(std::move(outputs_));
    outputs_.clear();
    ++sent_;
    return [writer = writer_, run_id = run_id_, seq = ++seq_, samples] {
      RecordsWire records{};
      records.run_id = run_id;
      records.seq_no = seq;
      records.send_time_ns = wall_clock_ns();
      records.samples._maximum = records.samples._length = static_cast<uint32_t>(samples->size());
      records.samples._buffer = const_cast<OutputWire*>(samples->data());
      records.samples._release = false;
      return dds_write(writer, &records);
    };
  }

 private:
  dds_entity_t writer_ = 0;
  std::int64_t batch_ = 1, sent_ = 0;
  std::uint64_t run_id_ = 0, seq_ = 0;
  std::vector<OutputWire> outputs_;
};

template <typename InputWire, typename OutputWire>
class ComponentNode final : public GrantServer {
 public:
  using Served = Binding<InputWire, OutputWire>;

  ComponentNode(std::unique_ptr<Served> binding, const NodeOptions& options)
      : GrantServer(binding->role(), options), binding_(std::move(binding)) {}

  ~ComponentNode() override {
    if (!served_) return;
    dds_wait_for_acks(output_writer_, DDS_SECS(1));
    if (records_.active()) dds_wait_for_acks(records_.writer(), DDS_SECS(1));
  }

  ExitCounts exit_counts() const override {
    ExitCounts counts = binding_->exit_counts();
    if (records_.active()) {
      counts.emplace_back("records_samples", records_.sent());
      counts.emplace_back("records_batch", sends_blocks_ ? scenario_->run.block : records_.batch());
    }
    if (sends_blocks_) counts.emplace_back("block_steps", scenario_->run.block);
    if (grant_blocks_ > 0) counts.emplace_back("grant_blocks", grant_blocks_);
    if (!readers_without_blocks_.empty())
      counts.emplace_back("per_step_readers", static_cast<std::int64_t>(readers_without_blocks_.size()));
    if (cursors_.lead() > 0) {
      counts.emplace_back("pipeline_lead", cursors_.lead());
      counts.emplace_back("published_ahead", cursors_.published_ahead());
    }
    if (parked_.parked_count() > 0) counts.emplace_back("held_back", parked_.parked_count());
    return counts;
  }

 private:
  // The readers and writers are created only now: with qcar-link relays the controller and the actuator
  // read what the relay republishes, and the output writer's user data says how the outputs are recorded.
  void prepare() override {
    binding_->prepare(*scenario_);
    const bool pipelined = scenario_->run.schedule == Schedule::kDependencies && binding_->pipelines();
    prepare_ports(pipelined ? binding_->lead_steps() : 0);
    create_output_writers();
    create_input_readers();
    if (input_.link != nullptr)
      inputs_.configure(input_.link->max_delay_ns / scenario_->run.step_ns + 1, input_.link->hold_on_missing);
  }

  // Takes what has arrived and acts on every grant whose input is there, in order (state_mutex_ held).
  void act_while_ready() override {
    if (!parked_.empty()) return;  // serve() writes them first: outputs keep their order
    take_grants();
    drain_inputs();
    if (ahead_.reads) drain_previews();
    if (cursors_.lead() > 0) return act_pipelined();
    while (!cursors_.empty() && input_ready(cursors_.front())) {
      const qcar_StepGrant grant = cursors_.front();
      stop_announcing();  // a grant: the orchestrator has seen us READY
      last_activity_ = dds_time();
      if (grant.action == qcar_ACTION_END) {
        cursors_.pop_front();
        ended_ = true;
        return;
      }
      if (!may_write()) return;
      cursors_.pop_front();
      act(grant);
      if (!parked_.empty()) return;  // serve() retries it first, woken by the listener
    }
  }

  // Pipelining (lead > 0; GrantCursors, dds/grant_server.hpp): each grant's input is
  // consumed as it arrives, and each output published once the inputs it
  // depends on are in. Called with state_mutex_ held.
  // One input at a time, and after each what it lets us publish, also when
  // a block brings many: output k before input k + 1 (a binding may keep
  // only the inputs it still needs; docs/participant-library.md).
  void act_pipelined() {
    bool stamped = false;
    for (bool progress = true; progress;) {
      progress = false;
      const qcar_StepGrant* g = cursors_.next_to_consume();
      if (g != nullptr && input_ready(*g) && cursors_.published_through() >= cursors_.consumed_through()) {
        check_grant(*g, cursors_.consumed_through() + 1);
        binding_->consume(*g, consume(g->grant_step, g->input_step));
        cursors_.consumed(g->grant_step);
        progress = true;
      }
      for (const qcar_StepGrant* next; (next = cursors_.next_to_publish()) != nullptr;) {
        const qcar_StepGrant grant = *next;
        stop_announcing();  // a grant: the orchestrator has seen us READY
        if (!std::exchange(stamped, true)) last_activity_ = dds_time();  // once a call: it bounds a wait of seconds
        if (!may_write()) return;
        check_grant(grant, binding_->next_grant_step(last_step_));
        cursors_.published(grant.grant_step);
        last_step_ = grant.grant_step;
        if (std::optional<OutputWire> out = binding_->output(grant)) publish(*out);
        progress = true;
        if (!parked_.empty()) break;
      }
      if (cursors_.drop_done_and_reach_end()) {
        stop_announcing();
        last_activity_ = dds_time();
        ended_ = true;
        return;
      }
      if (!parked_.empty()) return;
    }
  }

  // The input reader, and the block reader where our producer may send
  // blocks (lockstep, run.block > 1, a producer with a records topic the
  // permissions allow); the input reader's user data tells it we read them.
  void create_input_readers() {
    const char* blocks_topic = role_info(input_.producer).records_topic;
    const Qos qos = lockstep_qos();
    if (scenario_->run.pacing == Pacing::kLockstep && scenario_->run.block > 1 && *blocks_topic != '\0') {
      const auto refused = [&](const char* why) {
        log("warning: cannot read %s (%s), so each input comes on its own; run deploy/security/make-pki.sh again",
            blocks_topic, why);
      };
      // A PKI that predates blocks refuses the topic itself.
      try {
        block_reader_ = partition_.optional_reader(
            partition_.topic(WireType<InputWire>::records_descriptor(), blocks_topic), qos.get(), refused);
      } catch (const DdsError& e) {
        refused(e.what());
      }
      if (block_reader_ > 0) {
        waiter_.attach_data(block_reader_);
        watch_reader(block_reader_);  // its match can be the last one await_matches() waits for
        dds_qset_userdata(qos.get(), kBlocksUserData, std::strlen(kBlocksUserData));
      }
    }
    input_reader_ = partition_.reader(partition_.topic(WireType<InputWire>::descriptor(), input_.topic), qos.get());
    waiter_.attach_data(input_reader_);
    watch_reader(input_reader_);
  }

  void drain_inputs() {
    const int64_t now = wall_clock_ns();
    // In lockstep over ideal links each role waits for the one before it, so
    // an input is at most one step ahead of us. A delayed or lossy link lets
    // the others run on held samples, up to run.lookahead + 1 steps ahead of
    // the orchestrator, which is at most one step ahead of us. In real time
    // the producer does not wait for us. (docs/protocol.md)
    // Pipelining: a pipelined role consumes up to its lead behind its last
    // published step, and its consumer's inputs come up to that lead ahead.
    const int64_t oldest =
        (cursors_.lead() > 0 ? cursors_.consumed_through() : last_step_) + 1 - inputs_.retention_steps();
    const int64_t newest = scenario_->run.pacing == Pacing::kRealtime ? scenario_->run.steps()
                           : ideal_links_ && scenario_->run.schedule != Schedule::kDependencies
                               ? last_step_ + 1
                               : last_step_ + 2 + scenario_->run.lookahead_steps;
    // What may not be used is dropped and counted (docs/protocol.md, "Untrusted samples").
    const auto admit = [&](const InputWire& s) {
      if (!rejected_.admit(s.run_id == run_id_, inputs_.has(s.sample_step), s.sample_step, oldest, newest)) return;
      require_finite(s, "a received sample");
      if (const auto at = arrival(now)) inputs_.add(s, now - s.send_time_ns, *at);
    };
    take_all<InputWire>(input_reader_, [&](const InputWire& s, const dds_sample_info_t& info) {
      // Only the producer's writer is heard (docs/protocol.md, "Identity"):
      // a stranger's well-formed sample within the window would be used.
      if (s.run_id == run_id_ && !from_producer(info.publication_handle)) return void(++rejected_.unexpected);
      admit(s);
    });
    if (block_reader_ <= 0) return;
    using Block = typename WireType<InputWire>::Records;
    take_all<Block>(block_reader_, [&](const Block& block, const dds_sample_info_t& info) {
      const bool ours = block.run_id == run_id_;
      if (ours && !from_producer_blocks(info.publication_handle)) return void(++rejected_.unexpected);
      for (uint32_t i = 0; i < block.samples._length; ++i) {
        const InputWire& s = block.samples._buffer[i];
        // A block of another run holds no sample of ours.
        if (!ours && s.run_id == run_id_) return void(++rejected_.unexpected);
        admit(s);
      }
    });
  }

  bool input_ready(const qcar_StepGrant& g) const {
    if (ahead_.reads && g.action != qcar_ACTION_END && !previews_.ready_for(g.grant_step)) return false;
    return !consumes(g.action) || inputs_.ready_for(g.input_step);
  }

  // The sample a grant names (InputBuffer::take()); the clock only in real time.
  Delivered<InputWire> consume(int64_t grant_step, int64_t input_step) {
    return inputs_.take(grant_step, input_step, input_step == kNewestArrived ? wall_clock_ns() : 0);
  }

  void act(const qcar_StepGrant& g) {
    check_grant(g, binding_->next_grant_step(last_step_));
    last_step_ = g.grant_step;
    const Delivered<InputWire> in = consumes(g.action) ? consume(g.grant_step, g.input_step) : Delivered<InputWire>{};
    if (ahead_.reads)
      previews_.hand_on(g.grant_step, wall_clock_ns(), [&](const RoadPreviewSample& p) { binding_->on_preview(p); });
    if (ahead_.publishes) publish_previews(binding_->previews_for(g, g.grant_step + ahead_.horizon_steps));
    if (std::optional<OutputWire> out = binding_->act(g, in)) publish(*out);
  }

  void publish(OutputWire& out) {
    out.run_id = run_id_;
    require_finite(out, "its output");
    out.seq_no = ++output_seq_;
    if (sends_blocks_) {  // to the consumer and the orchestrator, in a block
      // Blocks of B steps, each role's from its phase (graph::ends_block), stamped as they leave:
      // within the loop's span each computes a whole block from its producer's previous one.
      records_.add(out, scenario_->run.block);
      if (graph::ends_block(*scenario_, role_, out.sample_step)) send_records();
      return;
    }
    out.send_time_ns = wall_clock_ns();
    write_or_park(output_writer_, out);
    if (records_.active() && records_.add(out)) send_records();
  }

  // ---- Records in batches (RecordsBatcher) --------------------------------

  // The output writer, and the records writer when the outputs go to the
  // orchestrator in batches: a run with run.record_batch > 1, a role the
  // orchestrator records, and a records topic the permissions allow (a
  // secure run whose PKI predates it records each output on its own).
  void create_output_writers() {
    const int64_t batch = !output_port_.read_by_orchestrator ? 1 : scenario_->run.record_batch;
    const char* records_topic = role_info(role_).records_topic;
    if (batch > 1 && *records_topic != '\0') {
      records_writer_ = partition_.optional_writer(
          WireType<typename RecordsBatcher<OutputWire>::RecordsWire>::descriptor(), records_topic,
          nonblocking_lockstep_qos().get(), [&](const char* why) {
            log("warning: cannot publish %s (%s), so each output goes to the orchestrator on its own; in secure "
                "mode, run deploy/security/make-pki.sh DIR again",
                records_topic, why);
          });
      if (records_writer_ > 0) watch_writer(records_writer_);
    }
    records_.open(records_writer_, batch, run_id_);
    const dds_entity_t output = partition_.topic(WireType<OutputWire>::descriptor(), connection_from(role_).topic);
    // A component's write never blocks: it happens in the receive thread
    // (dds/grant_server.hpp), which must stay free to take the
    // acknowledgements a blocked writer waits for. A write the history
    // cannot take yet is parked instead.
    const Qos qos = nonblocking_lockstep_qos();
    // Tells the orchestrator to record us from the records topic, not from this one.
    if (records_.active()) dds_qset_userdata(qos.get(), kRecordsUserData, std::strlen(kRecordsUserData));
    output_writer_ = partition_.writer(output, qos.get());
    watch_writer(output_writer_);
  }

  // After the listener: a full batch has left already; the rest may wait
  // while we have granted steps to publish, or while the orchestrator does
  // not need them yet (records_due()).
  void send_records_if_due() override {
    if (records_.empty()) return;
    if (sends_blocks_) return;  // at the block's end (publish()), or when it stalls (flush_stalled_block())
    if (cursors_.holds_grant_after(last_step_)) return;  // more to publish first
    if (records_due(records_.oldest_step(), cursors_.granted_through(), scenario_->run.lookahead_steps,
                    scenario_->run.steps()))
      send_records();
  }

  // Parked like any other write when the history cannot take it yet.
  void send_records() {
    if (!records_.empty()) parked_.write_or_park(records_.take(sends_blocks_));
  }

  // A block the schedule does not let us finish (run.block above the slack,
  // a short lookahead) leaves once it has not grown since the last look.
  void flush_stalled_block() override {
    if (!sends_blocks_ || records_.empty()) return;
    const std::int64_t newest = records_.newest_step();
    if (newest == stalled_at_ && parked_.empty()) send_records();
    stalled_at_ = records_.empty() ? -1 : newest;
  }
  bool holds_block() const override { return !records_.empty(); }

  // On the way out: what is buffered goes now, without waiting for room.
  void send_records_now() override {
    if (!records_.empty() && parked_.empty()) send_records();
  }

  std::unique_ptr<Served> binding_;
  // Records in batches: the writer (none: the orchestrator reads the output
  // topic), the steps per records sample and the outputs not yet sent.
  RecordsBatcher<OutputWire> records_;
  InputBuffer<InputWire> inputs_;
  uint64_t output_seq_ = 0;
  std::int64_t stalled_at_ = -1;  // the newest step of the block held at the last look
};

}  // namespace qcar::dds
