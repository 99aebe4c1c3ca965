// The one DDS node that serves every component's binding (dds/binding.hpp):
// the life cycle (dds/participant.hpp), the grant queue, the input buffers by
// step, the listeners, parked writes, the untrusted-sample checks and the
// teardown. It knows no role: what differs between roles is the binding's.
// (A relay, qcar-link, is served by dds/relay_node.hpp.)
//
// A component acts on step grants, each on the input sample the grant names
// (the delivery schedule), until ACTION_END. It exits by itself with an
// error when the orchestrator disappears (its grant writer unmatches) or
// nothing arrives within --grant-timeout.
#pragma once

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <deque>
#include <exception>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "common/errors.hpp"
#include "common/samples.hpp"
#include "dds/binding.hpp"
#include "dds/grant_server.hpp"
#include "dds/node_buffers.hpp"
#include "dds/node_flow.hpp"
#include "dds/participant.hpp"
#include "dds/wire.hpp"

namespace qcar::dds {

template <typename InputWire, typename OutputWire>
class ComponentNode final : public GrantServer {
 public:
  using Served = Binding<InputWire, OutputWire>;

  ComponentNode(std::unique_ptr<Served> binding, const NodeOptions& options)
      : GrantServer(binding->role(), options), binding_(std::move(binding)) {
    for (const graph::Stage& stage : graph::stages())
      if (stage.role == role_) stages_.push_back(stage);
  }

  ~ComponentNode() override {
    if (!served_) return;
    dds_wait_for_acks(output_writer_, DDS_SECS(1));
    if (records_.active()) dds_wait_for_acks(records_.writer(), DDS_SECS(1));
  }

  ExitCounts exit_counts() const override {
    ExitCounts counts = binding_->exit_counts();
    if (records_.active()) {
      counts.emplace_back("records_samples", records_.sent());
      counts.emplace_back("records_batch", records_.batch());
    }
    if (cursors_.lead() > 0) {
      counts.emplace_back("pipeline_lead", cursors_.lead());
      counts.emplace_back("published_ahead", cursors_.published_ahead());
    }
    if (parked_.parked_count() > 0) counts.emplace_back("held_back", parked_.parked_count());
    return counts;
  }

 private:
  // The readers and writers are created only now: with qcar-link relays
  // the controller and the actuator read what the relay republishes, and
  // whether the outputs go to the orchestrator in records samples is in the
  // output writer's user data.
  void prepare() override {
    binding_->prepare(*scenario_);
    input_ = input_port(role_, *scenario_);
    output_port_ = output_port(role_, *scenario_);
    create_output_writers();
    input_reader_ = partition_.reader(partition_.topic(WireType<InputWire>::descriptor(), input_.topic),
                                        lockstep_qos().get());
    waiter_.attach_data(input_reader_);
    watch_reader(input_reader_);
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
    cursors_.set_lead(
        scenario_->run.schedule == Schedule::kDependencies && binding_->pipelines() ? binding_->lead_steps() : 0);
    if (input_.link != nullptr) {
      const NetworkLinkConfig& link = *input_.link;
      const TimeNs step_ns = scenario_->run.step_ns;
      inputs_.configure(link.max_delay_ns / step_ns + 1, link.hold_on_missing);
      // On the wall clock the receiver delays what it takes, unless a
      // qcar-link relay carries the link and delays it (the same rule).
      if (scenario_->run.pacing == Pacing::kRealtime && !relayed(connection_into(role_), *scenario_))
        wall_link_.emplace(link, step_ns);
    }
  }

  // Writers write only once the readers of the protocol's participants have
  // matched them, by identity: our output reaches the consumer (and the
  // orchestrator, which records it), our status reaches the orchestrator,
  // and our input reader knows the producer's writer (a volatile reader
  // drops what a writer sent before the reader matched it). Any number of
  // other readers (an observer, a stranger) neither counts nor is needed
  // (docs/protocol.md, "Identity").
  bool matched() override {
    const bool orchestrator_reads = output_port_.read_by_orchestrator && !records_.active();
    // An old secure PKI: permissions decide who may match, and only the
    // orchestrator's identity is known (from the run configuration). It
    // also has a reader on our output topic while the run starts, to watch
    // our writer: that one must not pass for the consumer's.
    if (!knows_identities())
      return reaches_one_besides(output_writer_, orchestrator_key_) &&
             (!orchestrator_reads || reaches_all(output_writer_, {orchestrator_key_})) &&
             reaches_all(status_writer_, {orchestrator_key_}) &&
             (!records_.active() || reaches_all(records_.writer(), {orchestrator_key_})) &&
             subscription_matched(input_reader_) >= 1 &&
             (!ahead_.publishes || publication_matched(preview_writer_) >= 1) &&
             (!ahead_.reads || subscription_matched(preview_reader_) >= 1);
    std::vector<std::string> readers = {peer(output_port_.consumer)};
    if (orchestrator_reads) readers.push_back(orchestrator_key_);
    return reaches_all(output_writer_, readers) && reaches_all(status_writer_, {orchestrator_key_}) &&
           (!records_.active() || reaches_all(records_.writer(), {orchestrator_key_})) &&
           hears_writer(input_reader_, peer(input_.producer)) &&
           (!ahead_.publishes || reaches_all(preview_writer_, {peer(ahead_.peer)})) &&
           (!ahead_.reads || hears_writer(preview_reader_, peer(ahead_.peer)));
  }

  std::vector<dds_entity_t> listened_readers() const override {
    std::vector<dds_entity_t> readers = {grant_reader_, input_reader_};
    if (ahead_.reads) readers.push_back(preview_reader_);
    return readers;
  }

  void await_matches() override {
    const dds_time_t deadline = dds_time() + static_cast<dds_duration_t>(options_.config_timeout_s * 1e9);
    while (!matched()) wait_until(deadline, "waiting for the other participants to match our writers");
  }

  // Takes what has arrived and acts on every grant whose input is there, in
  // order. Called with state_mutex_ held.
  void act_while_ready() override {
    if (!parked_.empty()) return;  // serve() writes them first: outputs keep their order
    take_all<qcar_StepGrant>(grant_reader_, [&](const qcar_StepGrant& g, const dds_sample_info_t&) {
      if (g.run_id != run_id_ || g.role != role_) return;
      check_aborted(g);
      cursors_.add(g);
    });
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

  // Pipelining (lead > 0; GrantCursors, dds/node_flow.hpp): each grant's input is
  // consumed as it arrives, and each output published once the inputs it
  // depends on are in. Called with state_mutex_ held.
  void act_pipelined() {
    for (bool progress = true; progress;) {
      progress = false;
      for (const qcar_StepGrant* g; (g = cursors_.next_to_consume()) != nullptr && input_ready(*g);) {
        check_grant(*g, cursors_.consumed_through() + 1);
        binding_->consume(*g, consume(g->grant_step, g->input_step));
        cursors_.consumed(g->grant_step);
        progress = true;
      }
      for (const qcar_StepGrant* next; (next = cursors_.next_to_publish()) != nullptr;) {
        const qcar_StepGrant grant = *next;
        stop_announcing();  // a grant: the orchestrator has seen us READY
        last_activity_ = dds_time();
        if (!may_write()) return;
        check_grant(grant);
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

  // When a received sample counts as arrived. In real-time pacing the
  // link's model (network.<link>.*) is applied here on the wall clock:
  // nullopt for a lost sample.
  std::optional<int64_t> arrival(int64_t now) {
    if (!wall_link_) return now;
    const std::optional<int64_t> delay_ns = wall_link_->draw_wall_clock_delay_ns(scenario_->run.realtime_scale);
    if (!delay_ns) return std::nullopt;
    return now + *delay_ns;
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
    take_all<InputWire>(input_reader_, [&](const InputWire& s, const dds_sample_info_t& info) {
      // Only the producer's writer is heard (docs/protocol.md, "Identity"):
      // a stranger's well-formed sample within the window would be used.
      if (s.run_id == run_id_ && !from_producer(info.publication_handle)) return void(++rejected_.unexpected);
      // What may not be used is dropped and counted (docs/protocol.md, "Untrusted samples").
      if (!rejected_.admit(s.run_id == run_id_, inputs_.has(s.sample_step),
                           s.sample_step, oldest, newest))
        return;
      require_finite(s, "a received sample");
      if (const auto at = arrival(now)) inputs_.add(s, now - s.send_time_ns, *at);
    });
  }

  // The road preview: each step once, from its producer's writer alone, at
  // most as far ahead as the producer can be (it samples up to
  // run.lookahead + 1 steps ahead of us, and sends P steps further).
  void drain_previews() {
    const int64_t now = wall_clock_ns();
    // On the wall clock a step's preview may come late: it stays usable until its step.
    const int64_t oldest =
        scenario_->run.pacing == Pacing::kRealtime ? last_step_ + 1 : previews_.handed_on_through() + 1;
    const int64_t ahead = scenario_->run.pacing == Pacing::kRealtime ? scenario_->run.steps()
                                                                     : last_step_ + 2 + scenario_->run.lookahead_steps;
    const int64_t newest = ahead + ahead_.horizon_steps;
    take_all<qcar_RoadPreview>(preview_reader_, [&](const qcar_RoadPreview& s, const dds_sample_info_t& info) {
      if (s.run_id == run_id_ && !written_by(preview_reader_, info.publication_handle, ahead_.peer, preview_writers_))
        return void(++rejected_.unexpected);
      if (!rejected_.admit(s.run_id == run_id_, previews_.has(s.sample_step), s.sample_step, oldest, newest))
        return;
      require_finite(s, "a received road preview");
      // In real time it crosses our input link's wall-clock model, as the inputs do.
      if (const auto at = arrival(now)) previews_.add(s.sample_step, from_wire(s), *at);
    });
  }

  // Whether a writer belongs to our producer's participant; kept per writer.
  bool from_producer(dds_instance_handle_t writer) {
    return written_by(input_reader_, writer, input_.producer, input_writers_);
  }

  bool written_by(dds_entity_t reader, dds_instance_handle_t writer, std::int32_t role, WriterVerdicts& verdicts) {
    if (!knows_identities()) return true;  // as matched(): permissions decide who writes
    return verdicts.belongs(reader, writer, peer(role));
  }

  // Its role's stage that performs `action`; nullptr for an action it does not perform.
  const graph::Stage* stage_for(std::int32_t action) const {
    for (const graph::Stage& stage : stages_)
      if (stage.action == action) return &stage;
    return nullptr;
  }
  bool consumes(std::int32_t action) const {
    const graph::Stage* stage = stage_for(action);
    return stage != nullptr && stage->input >= 0;
  }

  bool input_ready(const qcar_StepGrant& g) const {
    if (ahead_.reads && g.action != qcar_ACTION_END && !previews_.ready_for(g.grant_step))
      return false;
    return !consumes(g.action) || inputs_.ready_for(g.input_step);
  }

  // The sample a grant names (InputBuffer::take()).
  Delivered<InputWire> consume(int64_t grant_step, int64_t input_step) {
    return inputs_.take(grant_step, input_step, wall_clock_ns());
  }

  // Grants come from the network: a wrong one is an error to report, not a
  // broken invariant of the component.
  // expected_step: the step it must be for (the pipelined consumption's own
  // cursor; by default the next after the last acted on).
  void check_grant(const qcar_StepGrant& g, std::optional<int64_t> expected_step = std::nullopt) const {
    if (stage_for(g.action) == nullptr)
      throw ProtocolError("step grant with action " + std::to_string(g.action) + ", which the " +
                          role_name(role_) + " does not perform");
    const int64_t expected = expected_step ? *expected_step : binding_->next_grant_step(last_step_);
    if (g.grant_step != expected)
      throw ProtocolError("step grant for step " + std::to_string(g.grant_step) + " (action " +
                          std::to_string(g.action) + ") out of order: expected step " + std::to_string(expected));
  }

  void act(const qcar_StepGrant& g) {
    check_grant(g);
    last_step_ = g.grant_step;
    const Delivered<InputWire> in = consumes(g.action) ? consume(g.grant_step, g.input_step) : Delivered<InputWire>{};
    if (ahead_.reads)
      previews_.hand_on(g.grant_step, wall_clock_ns(), [&](const RoadPreviewSample& p) { binding_->on_preview(p); });
    if (ahead_.publishes) {
      for (const RoadPreviewSample& p : binding_->previews_for(g, g.grant_step + ahead_.horizon_steps)) {
        qcar_RoadPreview w{};
        to_wire(p, w);
        w.run_id = run_id_;
        require_finite(w, "its road preview");
        w.seq_no = ++preview_seq_;
        w.send_time_ns = wall_clock_ns();
        write_or_park(preview_writer_, w);
      }
    }
    if (std::optional<OutputWire> out = binding_->act(g, in)) publish(*out);
  }

  void publish(OutputWire& out) {
    out.run_id = run_id_;
    require_finite(out, "its output");
    out.seq_no = ++output_seq_;
    out.send_time_ns = wall_clock_ns();
    write_or_park(output_writer_, out);
    if (records_.active() && records_.add(out)) send_records();
  }

  // ---- Records in batches (RecordsBatcher, dds/node_buffers.hpp) ---------

  // The output writer, and the records writer when the outputs go to the
  // orchestrator in batches: a run with run.record_batch > 1, a role the
  // orchestrator records, and a records topic the permissions allow (a
  // secure run whose PKI predates it records each output on its own).
  void create_output_writers() {
    const int64_t batch = !output_port_.read_by_orchestrator ? 1 : scenario_->run.record_batch;
    const char* records_topic = role_info(role_).records_topic;
    dds_entity_t records_writer = 0;
    if (batch > 1 && *records_topic != '\0') {
      records_writer = partition_.optional_writer(
          WireType<typename RecordsBatcher<OutputWire>::RecordsWire>::descriptor(), records_topic,
          nonblocking_lockstep_qos().get(), [&](const char* why) {
            log("warning: cannot publish %s (%s), so each output goes to the orchestrator on its own; in secure "
                "mode, run deploy/security/make-pki.sh DIR again",
                records_topic, why);
          });
      if (records_writer > 0) watch_writer(records_writer);
    }
    records_.open(records_writer, batch, run_id_);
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
    if (cursors_.holds_grant_after(last_step_)) return;  // more to publish first
    if (records_due(records_.oldest_step(), cursors_.granted_through(), scenario_->run.lookahead_steps, scenario_->run.steps()))
      send_records();
  }

  // Parked like any other write when the history cannot take it yet.
  void send_records() {
    if (!records_.empty()) parked_.write_or_park(records_.take());
  }

  // On the way out: what is buffered goes now, without waiting for room.
  void send_records_now() override {
    if (records_.empty() || !parked_.empty()) return;
    send_records();
  }

  // Written now, or parked behind the writes already waiting.
  template <typename Wire>
  void write_or_park(dds_entity_t writer, const Wire& sample) {
    parked_.write_or_park([writer, sample] { return dds_write(writer, &sample); });
  }

  // A sample with a non-finite value ends the run with an error naming it.
  template <typename Wire>
  static void require_finite(const Wire& sample, const char* what) {
    const std::string bad = first_non_finite(sample);
    if (!bad.empty())
      throw ProtocolError(std::string(what) + " for step " + std::to_string(sample.sample_step) +
                          " has a non-finite value: " + bad);
  }

  std::unique_ptr<Served> binding_;
  std::vector<graph::Stage> stages_;  // its role's, from the run's graph
  InputPort input_;
  OutputPort output_port_;
  dds_entity_t input_reader_ = 0, output_writer_ = 0;
  GrantCursors cursors_;  // the grants held, and how far we are in them
  // Records in batches: the writer (0: none, the orchestrator reads the
  // output topic), the steps per records sample and the outputs not yet sent.
  RecordsBatcher<OutputWire> records_;
  InputBuffer<InputWire> inputs_;
  bool ideal_links_ = true;
  std::optional<NetworkLink> wall_link_;  // real-time pacing, applied here (not by a qcar-link)
  uint64_t output_seq_ = 0;
  WriterVerdicts input_writers_;  // from_producer()'s answers
  // The road preview (controller.road = "preview"), our port beside the lockstep.
  AheadPort ahead_;
  dds_entity_t preview_writer_ = 0, preview_reader_ = 0;
  PreviewBuffer previews_;
  uint64_t preview_seq_ = 0;
  WriterVerdicts preview_writers_;  // written_by()'s answers
};

}  // namespace qcar::dds
