// The one DDS node that serves every role's binding (dds/binding.hpp): the
// life cycle (dds/member.hpp), the grant queue, the input buffers by step,
// the listeners, parked writes, the untrusted-sample checks and the
// teardown. It knows no role: what differs between roles is the binding's.
//
// A component acts on step grants, each on the input sample the grant names
// (the delivery schedule), until ACTION_END. A relay republishes each input
// sample after the wall-clock delay its binding draws. Either exits by
// itself with an error when the orchestrator disappears (its grant writer
// unmatches) or nothing arrives within --grant-timeout.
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
#include "dds/member.hpp"
#include "dds/wire.hpp"

namespace qcar::dds {

template <typename InputWire, typename OutputWire>
class ComponentNode final : public Member {
 public:
  using Served = Binding<InputWire, OutputWire>;

  ComponentNode(std::unique_ptr<Served> binding, const NodeOptions& options)
      : Member(binding->role(), options), binding_(std::move(binding)) {}

  ~ComponentNode() override {
    if (!served_) return;
    dds_wait_for_acks(output_writer_, DDS_SECS(1));
    if (records_writer_ > 0) dds_wait_for_acks(records_writer_, DDS_SECS(1));
  }

  static Qos nonblocking_lockstep_qos() {
    Qos qos = lockstep_qos();
    dds_qset_reliability(qos.get(), DDS_RELIABILITY_RELIABLE, 0);
    return qos;
  }

  std::string exit_message() const override {
    if (binding_->forwards())
      return "relayed " + std::to_string(relayed_) + " samples, dropped " + std::to_string(dropped_) +
             (pending_.empty() ? "" : ", " + std::to_string(pending_.size()) + " still in flight at the end");
    std::string message = binding_->exit_note();
    if (records_writer_ > 0)
      message += (message.empty() ? "" : "; ") + std::string("recorded in ") + std::to_string(records_sent_) +
                 " records sample(s) of up to " + std::to_string(record_batch_) + " steps";
    if (lead_ > 0)
      message += (message.empty() ? "" : "; ") + std::string("pipelined with lead ") + std::to_string(lead_) +
                 ": published " + std::to_string(published_ahead_) + " output(s) ahead of their grant's input";
    if (parked_writes_ == 0) return message;
    return (message.empty() ? "" : message + "; ") + "held back " + std::to_string(parked_writes_) +
           " output(s) until their readers had acknowledged enough (the writer's history was full)";
  }

 private:
  // The readers and writers are created only now: with qcar-link relays
  // the controller and the actuator read what the relay republishes, and
  // whether the outputs go to the orchestrator in records samples is in the
  // output writer's user data.
  void prepare() override {
    binding_->prepare(*scenario_);
    input_ = binding_->input();
    output_port_ = binding_->output();
    create_output_writers();
    input_reader_ = participant_.reader(participant_.topic(WireType<InputWire>::descriptor(), input_.topic),
                                        lockstep_qos().get());
    waiter_.attach_data(input_reader_);
    watch_reader(input_reader_);
    preview_ = binding_->preview_port();
    if (preview_.publishes || preview_.reads) {
      const dds_entity_t topic = participant_.topic(WireType<qcar_RoadPreview>::descriptor(), kRoadPreviewTopic);
      if (preview_.publishes) {
        preview_writer_ = participant_.writer(topic, nonblocking_lockstep_qos().get());  // written as the output
        watch_writer(preview_writer_);
      }
      if (preview_.reads) {
        preview_reader_ = participant_.reader(topic, lockstep_qos().get());
        waiter_.attach_data(preview_reader_);
        watch_reader(preview_reader_);
      }
    }
    ideal_links_ = scenario_->network.sensor.ideal() && scenario_->network.command.ideal();
    lead_ = scenario_->run.pipelined && binding_->pipelines() ? binding_->lead_steps() : 0;
    if (input_.link != nullptr) {
      const NetworkLinkConfig& link = *input_.link;
      const TimeNs step_ns = scenario_->run.step_ns;
      retention_steps_ = link.max_delay_ns / step_ns + 1;
      hold_on_missing_ = link.hold_on_missing;
      if (scenario_->run.realtime && !scenario_->run.link_processes && !binding_->forwards()) {
        wall_link_.emplace(link, step_ns);
        wall_link_delay_ns_ = link.delay_ns;
        wall_link_max_delay_ns_ = link.max_delay_ns;
      }
    }
  }

  // Writers write only once the readers of the protocol's participants have
  // matched them, by identity: our output reaches the consumer (and the
  // orchestrator, which records it), our status reaches the orchestrator,
  // and our input reader knows the producer's writer (a volatile reader
  // drops what a writer sent before the reader matched it). Any number of
  // other readers (an observer, a stranger) neither counts nor is needed
  // (docs/protocol.md, "Identity").
  bool matched() {
    const bool orchestrator_reads = output_port_.read_by_orchestrator && records_writer_ <= 0;
    const int32_t output_readers = orchestrator_reads ? 2 : 1;
    if (!knows_identities())  // an old secure PKI: permissions decide who may match
      return publication_matched(output_writer_) >= output_readers && publication_matched(status_writer_) >= 1 &&
             (records_writer_ <= 0 || publication_matched(records_writer_) >= 1) &&
             subscription_matched(input_reader_) >= 1 &&
             (!preview_.publishes || publication_matched(preview_writer_) >= 1) &&
             (!preview_.reads || subscription_matched(preview_reader_) >= 1);
    std::vector<std::string> readers = {peer(output_port_.consumer)};
    if (orchestrator_reads) readers.push_back(orchestrator_key_);
    return reaches(output_writer_, readers) && reaches(status_writer_, {orchestrator_key_}) &&
           (records_writer_ <= 0 || reaches(records_writer_, {orchestrator_key_})) &&
           hears(input_reader_, peer(input_.producer)) &&
           (!preview_.publishes || reaches(preview_writer_, {peer(preview_.peer)})) &&
           (!preview_.reads || hears(preview_reader_, peer(preview_.peer)));
  }

  void await_matches() override {
    const dds_time_t deadline = dds_time() + static_cast<dds_duration_t>(options_.config_timeout_s * 1e9);
    while (!matched()) wait_until(deadline, "waiting for the other participants to match our writers");
  }

  void serve() override {
    if (binding_->forwards())
      forward();
    else
      act_on_grants();
  }

  // ---- A component ------------------------------------------------------

  // The steps are taken in Cyclone's receive thread, in the data-available
  // listeners of the grant and input readers: each hop of a step then costs
  // one thread hand-off fewer. This thread only watches signals, the
  // orchestrator leaving and the grant timeout, finishes what the listeners
  // cannot do there (re-checking matches, a write that has to wait), and
  // reports what they ended with.
  void act_on_grants() {
    std::vector<dds_entity_t> readers = {grant_reader_, input_reader_};
    if (preview_.reads) readers.push_back(preview_reader_);
    for (dds_entity_t r : readers) waiter_.detach_data(r);
    {
      const std::lock_guard<std::mutex> lock(state_mutex_);
      last_activity_ = dds_time();
    }
    const ListenerScope listening(this, readers);
    on_data_available(0, this);  // what arrived before the listeners
    for (;;) {
      dds_time_t deadline = 0;
      bool recheck = false, parked = false, unparked = false;
      int64_t last = -1;
      {
        const std::lock_guard<std::mutex> lock(state_mutex_);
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
        if (!parked_writes_queue_.empty()) {
          while (!parked_writes_queue_.empty()) {
            const dds_return_t rc = parked_writes_queue_.front()();
            if (rc == DDS_RETCODE_TIMEOUT) break;
            check(rc, "dds_write");
            parked_writes_queue_.pop_front();
          }
          parked = !parked_writes_queue_.empty();
          unparked = !parked;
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
      wake_by(deadline);
    }
  }

  dds_duration_t grant_timeout() const { return static_cast<dds_duration_t>(options_.grant_timeout_s * 1e9); }

  // Sets, and on leaving removes, the data-available listener of readers;
  // removing one waits for a callback in progress.
  class ListenerScope {
   public:
    ListenerScope(ComponentNode* node, std::vector<dds_entity_t> readers) : readers_(std::move(readers)) {
      dds_listener_t* listener = dds_create_listener(node);
      dds_lset_data_available(listener, &ComponentNode::on_data_available);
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

  static void on_data_available(dds_entity_t, void* arg) {
    ComponentNode& node = *static_cast<ComponentNode*>(arg);
    const std::lock_guard<std::mutex> lock(node.state_mutex_);
    if (node.failure_ || node.ended_) return;
    try {
      node.act_while_ready();
      node.send_records_if_due();
    } catch (...) {
      node.failure_ = std::current_exception();
    }
    if (node.failure_ || node.ended_) dds_set_guardcondition(node.guard_, true);
  }

  // Takes what has arrived and acts on every grant whose input is there, in
  // order. Called with state_mutex_ held.
  void act_while_ready() {
    if (!parked_writes_queue_.empty()) return;  // act_on_grants() writes them first: outputs keep their order
    take_all<qcar_StepGrant>(grant_reader_, [&](const qcar_StepGrant& g, const dds_sample_info_t&) {
      if (g.run_id != run_id_ || g.role != role_) return;
      check_aborted(g);
      grants_.push_back(g);
      if (g.action != qcar_ACTION_END) granted_through_ = std::max(granted_through_, g.grant_step);
    });
    drain_inputs();
    if (preview_.reads) drain_previews();
    if (lead_ > 0) return act_pipelined();
    while (!grants_.empty() && input_ready(grants_.front())) {
      const qcar_StepGrant grant = grants_.front();
      grants_.pop_front();
      stop_announcing();  // a grant: the orchestrator has seen us READY
      last_activity_ = dds_time();
      if (grant.action == qcar_ACTION_END) {
        ended_ = true;
        return;
      }
      if (!may_write()) {
        grants_.push_front(grant);
        return;
      }
      act(grant);
      if (!parked_writes_queue_.empty()) {
        dds_set_guardcondition(guard_, true);
        return;
      }
    }
  }

  // The first write checks the matches again: a stale reader (another
  // run's process in the partition) may have counted at READY and left.
  // false: act_on_grants() re-checks them (that needs the receive thread)
  // and calls the listener again.
  bool may_write() {
    if (!matches_rechecked_ && !matched()) {
      recheck_matches_ = true;
      dds_set_guardcondition(guard_, true);
      return false;
    }
    matches_rechecked_ = true;
    return true;
  }

  // Pipelining (lead_ > 0; docs/protocol.md, "Pipelining"): two cursors
  // over the grants. Each grant's input is consumed as it arrives, in grant
  // order (consumed_through_), and grant k's output is published once the
  // inputs through k - lead are consumed (last_step_), usually before its
  // own. grants_ holds the grants one of the two has yet to pass, from step
  // min(consumed_through_, last_step_) + 1 on. Called with state_mutex_ held.
  void act_pipelined() {
    for (bool progress = true; progress;) {
      progress = false;
      const int64_t base = std::min(consumed_through_, last_step_) + 1;
      for (std::size_t c = static_cast<std::size_t>(consumed_through_ + 1 - base);
           c < grants_.size() && grants_[c].action != qcar_ACTION_END && input_ready(grants_[c]); ++c) {
        const qcar_StepGrant& g = grants_[c];
        check_grant(g, consumed_through_ + 1);
        binding_->consume(g, consume(g.grant_step, g.input_step));
        consumed_through_ = g.grant_step;
        progress = true;
      }
      for (std::size_t p = static_cast<std::size_t>(last_step_ + 1 - base);
           p < grants_.size() && grants_[p].action != qcar_ACTION_END &&
           grants_[p].grant_step - lead_ <= consumed_through_;
           ++p) {
        const qcar_StepGrant grant = grants_[p];
        stop_announcing();  // a grant: the orchestrator has seen us READY
        last_activity_ = dds_time();
        if (!may_write()) return;
        check_grant(grant);
        last_step_ = grant.grant_step;
        if (consumed_through_ < grant.grant_step) ++published_ahead_;
        if (std::optional<OutputWire> out = binding_->output(grant)) publish(*out);
        progress = true;
        if (!parked_writes_queue_.empty()) {
          dds_set_guardcondition(guard_, true);
          break;
        }
      }
      while (!grants_.empty() && grants_.front().action != qcar_ACTION_END &&
             grants_.front().grant_step <= std::min(consumed_through_, last_step_))
        grants_.pop_front();
      if (!grants_.empty() && grants_.front().action == qcar_ACTION_END) {  // all before it done
        stop_announcing();
        last_activity_ = dds_time();
        ended_ = true;
        return;
      }
      if (!parked_writes_queue_.empty()) return;
    }
  }

  // When a received sample counts as arrived. In real-time pacing the
  // link's model (network.<link>.*) is applied here on the wall clock:
  // nullopt for a lost sample.
  std::optional<int64_t> arrival(int64_t now) {
    if (!wall_link_) return now;
    const LinkDraw d = wall_link_->draw();
    const double delay_s = to_seconds(wall_link_delay_ns_) + d.extra_delay_s;
    if (d.lost || delay_s > to_seconds(wall_link_max_delay_ns_)) return std::nullopt;
    return now + static_cast<int64_t>(delay_s * scenario_->run.realtime_scale * 1e9);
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
    const int64_t oldest = (lead_ > 0 ? consumed_through_ : last_step_) + 1 - retention_steps_;
    const int64_t newest = scenario_->run.realtime                     ? scenario_->run.steps()
                           : ideal_links_ && !scenario_->run.pipelined ? last_step_ + 1
                                                                       : last_step_ + 2 + scenario_->run.lookahead_steps;
    take_all<InputWire>(input_reader_, [&](const InputWire& s, const dds_sample_info_t& info) {
      // Only the producer's writer is heard (docs/protocol.md, "Identity"):
      // a stranger's well-formed sample within the window would be used.
      if (s.run_id == run_id_ && !from_producer(info.publication_handle)) return void(++rejected_.unexpected);
      // What may not be used is dropped and counted (docs/protocol.md, "Untrusted samples").
      if (!rejected_.admit(s.run_id == run_id_, inputs_.count(s.sample_step) > 0 || s.sample_step == held_step_,
                           s.sample_step, oldest, newest))
        return;
      require_finite(s, "a received sample");
      if (const auto at = arrival(now)) inputs_[s.sample_step] = {s, now - s.send_time_ns, *at};
    });
  }

  // The road preview: each step once, from the plant's writer alone, at
  // most as far ahead as the plant can be (it samples up to run.lookahead
  // + 1 steps ahead of us, and sends P steps further).
  void drain_previews() {
    const int64_t now = wall_clock_ns();
    // On the wall clock a step's preview may come late: it stays usable until its step.
    const int64_t oldest = scenario_->run.realtime ? last_step_ + 1 : previews_fed_through_ + 1;
    const int64_t ahead =
        scenario_->run.realtime ? scenario_->run.steps() : last_step_ + 2 + scenario_->run.lookahead_steps;
    const int64_t newest = ahead + preview_.horizon_steps;
    take_all<qcar_RoadPreview>(preview_reader_, [&](const qcar_RoadPreview& s, const dds_sample_info_t& info) {
      if (s.run_id == run_id_ && !written_by(preview_reader_, info.publication_handle, preview_.peer, preview_writers_))
        return void(++rejected_.unexpected);
      if (!rejected_.admit(s.run_id == run_id_, previews_.count(s.sample_step) > 0, s.sample_step, oldest, newest))
        return;
      require_finite(s, "a received road preview");
      // In real time it crosses the sensor link's wall-clock model like the sensor samples.
      if (const auto at = arrival(now)) previews_[s.sample_step] = {from_wire(s), *at};
    });
  }

  // Whether the previews through `step` have all come.
  bool previews_ready(int64_t step) const {
    if (scenario_->run.realtime) return true;  // the wall clock waits for nothing: what has arrived is used
    for (int64_t j = previews_fed_through_ + 1; j <= step; ++j)
      if (previews_.count(j) == 0) return false;
    return true;
  }

  // Whether a writer belongs to our producer's participant; kept per writer.
  bool from_producer(dds_instance_handle_t writer) {
    return written_by(input_reader_, writer, input_.producer, input_writers_);
  }

  bool written_by(dds_entity_t reader, dds_instance_handle_t writer, std::int32_t role,
                  std::map<dds_instance_handle_t, bool>& answers) {
    const auto known = answers.find(writer);
    if (known != answers.end()) return known->second;
    if (!knows_identities()) return true;  // as matched(): permissions decide who writes
    const std::string key = writer_participant(reader, writer);
    const bool ok = !key.empty() && key == peer(role);
    if (!key.empty()) answers[writer] = ok;  // not cached when the writer is already gone
    return ok;
  }

  bool input_ready(const qcar_StepGrant& g) const {
    if (preview_.reads && g.action != qcar_ACTION_END && !previews_ready(g.grant_step + preview_.horizon_steps))
      return false;
    if (!binding_->consumes(g.action) || g.input_step < 0 || g.input_step == held_step_) return true;
    return inputs_.count(g.input_step) > 0;
  }

  // The sample a grant names: -1 is zero (the equilibrium); kNewestArrived
  // (real time) is the newest that has arrived by now; a sample held from
  // an earlier step is kept even after it left the buffer.
  Delivered<InputWire> consume(int64_t grant_step, int64_t input_step) {
    // Samples older than the link's longest delay can no longer be delivered fresh.
    inputs_.erase(inputs_.begin(), inputs_.lower_bound(grant_step - retention_steps_));
    if (input_step == kNewestArrived) {
      const int64_t now = wall_clock_ns();
      auto newest = inputs_.end();
      for (auto it = inputs_.begin(); it != inputs_.end() && it->first <= grant_step; ++it)
        if (it->second.available_ns <= now) newest = it;
      if (newest != inputs_.end() && newest->first > held_step_) {
        held_ = newest->second;
        held_step_ = newest->first;
      } else if (!hold_on_missing_ || held_step_ < 0) {
        return {};
      }
      return {held_.sample, held_step_, held_.latency_ns};
    }
    if (input_step < 0) return {};
    if (input_step != held_step_) {
      const auto it = inputs_.find(input_step);
      if (it == inputs_.end())
        throw ProtocolError("grant for step " + std::to_string(grant_step) + " names input step " +
                            std::to_string(input_step) + ", which was never received");
      held_ = it->second;
      held_step_ = input_step;
    }
    return {held_.sample, input_step, held_.latency_ns};
  }

  // Grants come from the network: a wrong one is an error to report, not a
  // broken invariant of the component.
  // expected_step: the step it must be for (the pipelined consumption's own
  // cursor; by default the next after the last acted on).
  void check_grant(const qcar_StepGrant& g, std::optional<int64_t> expected_step = std::nullopt) const {
    if (!binding_->performs(g.action))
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
    const Delivered<InputWire> in = binding_->consumes(g.action) ? consume(g.grant_step, g.input_step)
                                                                 : Delivered<InputWire>{};
    if (preview_.reads && scenario_->run.realtime) {  // those that have arrived by now, through the horizon
      const int64_t now = wall_clock_ns();
      previews_.erase(previews_.begin(), previews_.lower_bound(g.grant_step));  // too late for their step
      for (auto it = previews_.begin(); it != previews_.end() && it->first <= g.grant_step + preview_.horizon_steps;) {
        if (it->second.available_ns > now) {
          ++it;
          continue;
        }
        binding_->on_preview(it->second.sample);
        it = previews_.erase(it);
      }
    } else if (preview_.reads) {  // in step order, through the horizon of this step
      for (; previews_fed_through_ < g.grant_step + preview_.horizon_steps; ++previews_fed_through_) {
        const auto it = previews_.find(previews_fed_through_ + 1);
        if (it == previews_.end())  // input_ready() waited for them: a broken invariant, not bad input
          throw ProtocolError("the road preview for step " + std::to_string(previews_fed_through_ + 1) +
                              " is missing at step " + std::to_string(g.grant_step));
        binding_->on_preview(it->second.sample);
        previews_.erase(it);
      }
    }
    if (preview_.publishes) {
      for (const RoadPreviewSample& p : binding_->previews_for(g)) {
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
    if (records_writer_ > 0) {
      records_.push_back(out);
      if (static_cast<int64_t>(records_.size()) >= record_batch_) send_records();
    }
  }

  // ---- Records in batches (docs/protocol.md) ----------------------------

  using RecordsWire = typename WireType<OutputWire>::Records;

  // The output writer, and the records writer when the outputs go to the
  // orchestrator in batches: a run with run.record_batch > 1, a role the
  // orchestrator records, and a records topic the permissions allow (a
  // secure run whose PKI predates it records each output on its own).
  void create_output_writers() {
    record_batch_ = binding_->forwards() || !output_port_.read_by_orchestrator ? 1 : scenario_->run.record_batch;
    const char* records_topic = role_info(role_).records_topic;
    if (record_batch_ > 1 && *records_topic != '\0') {
      records_writer_ = participant_.optional_writer(
          WireType<RecordsWire>::descriptor(), records_topic, nonblocking_lockstep_qos().get(), [&](const char* why) {
            log("warning: cannot publish %s (%s), so each output goes to the orchestrator on its own; in secure "
                "mode, run deploy/security/make-pki.sh DIR again",
                records_topic, why);
          });
      if (records_writer_ > 0) watch_writer(records_writer_);
    }
    if (records_writer_ <= 0) record_batch_ = 1;
    const dds_entity_t output = participant_.topic(WireType<OutputWire>::descriptor(), binding_->output_topic());
    // A component's write never blocks: it happens in the receive thread
    // (see serve()), which must stay free to take the acknowledgements a
    // blocked writer waits for. A write the history cannot take yet is
    // parked instead. A relay writes from its own thread.
    const Qos qos = binding_->forwards() ? lockstep_qos() : nonblocking_lockstep_qos();
    // Tells the orchestrator to record us from the records topic, not from this one.
    if (records_writer_ > 0) dds_qset_userdata(qos.get(), kRecordsUserData, std::strlen(kRecordsUserData));
    output_writer_ = participant_.writer(output, qos.get());
    watch_writer(output_writer_);
  }

  // After the listener: a full batch has left already; the rest may wait
  // while we have granted steps to publish, or while the orchestrator does
  // not need them yet. It grants in halves of the lookahead L, so with
  // grants through H it waits at most for the rows through H - ceil(L/2),
  // or for the last row (docs/protocol.md, "Records in batches").
  void send_records_if_due() {
    if (records_.empty()) return;
    for (const qcar_StepGrant& g : grants_)
      if (g.action != qcar_ACTION_END && g.grant_step > last_step_) return;  // more to publish first
    const int64_t lookahead = scenario_->run.lookahead_steps;
    if (records_.front().sample_step + (lookahead + 1) / 2 <= granted_through_ ||
        granted_through_ >= scenario_->run.steps())
      send_records();
  }

  // Parked like any other write when the history cannot take it yet; the
  // parked write keeps the samples.
  void send_records() {
    if (records_.empty()) return;
    auto samples = std::make_shared<const std::vector<OutputWire>>(std::move(records_));
    records_.clear();
    ++records_sent_;
    const auto write = [writer = records_writer_, run_id = run_id_, seq = ++records_seq_, samples] {
      RecordsWire batch{};
      batch.run_id = run_id;
      batch.seq_no = seq;
      batch.send_time_ns = wall_clock_ns();
      batch.samples._maximum = batch.samples._length = static_cast<uint32_t>(samples->size());
      batch.samples._buffer = const_cast<OutputWire*>(samples->data());
      batch.samples._release = false;
      return dds_write(writer, &batch);
    };
    write_or_park(write);
  }

  // On the way out: what is buffered goes now, without waiting for room.
  void send_records_now() {
    if (records_.empty() || !parked_writes_queue_.empty()) return;
    send_records();
  }

  // A write the writer's history cannot take yet waits, behind any already
  // waiting: the samples keep their order.
  template <typename Wire>
  void write_or_park(dds_entity_t writer, const Wire& sample) {
    write_or_park([writer, sample] { return dds_write(writer, &sample); });
  }
  // `write` owns what it writes: a parked one runs later.
  void write_or_park(std::function<dds_return_t()> write) {
    const dds_return_t rc = parked_writes_queue_.empty() ? write() : DDS_RETCODE_TIMEOUT;
    if (rc == DDS_RETCODE_TIMEOUT) {
      parked_writes_queue_.push_back(std::move(write));
      ++parked_writes_;
    } else {
      check(rc, "dds_write");
    }
  }

  // A sample with a non-finite value ends the run with an error naming it.
  template <typename Wire>
  static void require_finite(const Wire& sample, const char* what) {
    const std::string bad = first_non_finite(sample);
    if (!bad.empty())
      throw ProtocolError(std::string(what) + " for step " + std::to_string(sample.sample_step) +
                          " has a non-finite value: " + bad);
  }

  // ---- A relay ----------------------------------------------------------

  // Republishes each sample unchanged after its wall-clock delay:
  // send_time_ns stays the producer's, so what the receiver measures is the
  // whole path.
  void forward() {
    const auto idle_timeout = grant_timeout();
    dds_time_t idle_deadline = dds_time() + idle_timeout;
    for (;;) {
      bool end = false;
      take_all<qcar_StepGrant>(grant_reader_, [&](const qcar_StepGrant& g, const dds_sample_info_t&) {
        if (g.run_id != run_id_ || g.role != role_) return;
        check_aborted(g);
        if (g.action != qcar_ACTION_END)
          throw ProtocolError("step grant with action " + std::to_string(g.action) + ", which the " +
                              role_name(role_) + " does not perform");
        end = true;
      });
      // The END may be taken before the last samples that arrived ahead of it
      // (another writer's): they are taken, and forwarded if due, first.
      const int64_t now = wall_clock_ns();
      take_all<InputWire>(input_reader_, [&](const InputWire& sample, const dds_sample_info_t&) {
        if (sample.run_id != run_id_) return void(++rejected_.wrong_run);
        stop_announcing();  // samples flow: the run has started
        idle_deadline = dds_time() + idle_timeout;
        last_step_ = sample.sample_step;
        const std::optional<int64_t> delay_ns = binding_->forward_delay_ns(sample);
        if (!delay_ns) return void(++dropped_);
        pending_.emplace(now + *delay_ns, sample);
      });
      while (!pending_.empty() && pending_.begin()->first <= wall_clock_ns()) {
        check(dds_write(output_writer_, &pending_.begin()->second), "dds_write");
        pending_.erase(pending_.begin());
        ++relayed_;
      }
      if (end) return;
      if (dds_time() >= idle_deadline) {
        char what[96];
        std::snprintf(what, sizeof what, "timed out after %.3g s without a sample or the end of the run",
                      options_.grant_timeout_s);
        throw RunAborted(what);
      }
      wake_by(pending_.empty() ? idle_deadline : std::min<dds_time_t>(idle_deadline, pending_.begin()->first));
    }
  }

  struct Buffered {
    InputWire sample{};
    int64_t latency_ns = -1;  // send to receive, wall clock
    int64_t available_ns = 0;  // when it counts as arrived: on receipt, or later by an injected wall-clock delay
  };

  std::unique_ptr<Served> binding_;
  InputPort input_;
  OutputPort output_port_;
  dds_entity_t input_reader_ = 0, output_writer_ = 0;
  std::deque<qcar_StepGrant> grants_;
  // Pipelining: the lead used (0: not pipelined), the last step whose input
  // was consumed, and the outputs published before their own grant's input.
  int64_t lead_ = 0;
  int64_t consumed_through_ = -1;
  int64_t published_ahead_ = 0;
  // Shared by the listeners and act_on_grants(), under state_mutex_.
  bool ended_ = false;
  bool recheck_matches_ = false, matches_rechecked_ = false;
  std::deque<std::function<dds_return_t()>> parked_writes_queue_;  // writes the histories could not take yet
  // Records in batches: the writer (0: none, the orchestrator reads the
  // output topic), the steps per records sample and the outputs not yet sent.
  dds_entity_t records_writer_ = 0;
  int64_t record_batch_ = 1;
  std::vector<OutputWire> records_;
  uint64_t records_seq_ = 0;
  int64_t records_sent_ = 0;
  int64_t granted_through_ = -1;  // the last step granted to us
  int64_t parked_writes_ = 0;
  std::exception_ptr failure_;
  dds_time_t last_activity_ = 0;
  std::map<int64_t, Buffered> inputs_;  // by step
  Buffered held_{};
  int64_t held_step_ = -1;
  int64_t retention_steps_ = 1;
  bool ideal_links_ = true;
  bool hold_on_missing_ = true;
  std::optional<NetworkLink> wall_link_;  // real-time pacing, applied here (not by a qcar-link)
  TimeNs wall_link_delay_ns_ = 0, wall_link_max_delay_ns_ = 0;
  uint64_t output_seq_ = 0;
  std::map<dds_instance_handle_t, bool> input_writers_;  // from_producer()'s answers
  // The road preview (controller.road = "preview").
  PreviewPort preview_;
  dds_entity_t preview_writer_ = 0, preview_reader_ = 0;
  struct PendingPreview {
    RoadPreviewSample sample;
    int64_t available_ns = 0;  // when it counts as arrived (real-time pacing)
  };
  std::map<int64_t, PendingPreview> previews_;  // received, by step, not yet handed on
  int64_t previews_fed_through_ = -1;
  uint64_t preview_seq_ = 0;
  std::map<dds_instance_handle_t, bool> preview_writers_;  // written_by()'s answers
  // A relay's samples in flight, by wall-clock release time (equal times keep arrival order).
  std::multimap<int64_t, InputWire> pending_;
  int64_t relayed_ = 0, dropped_ = 0;
};

// The process main of a role: serves `binding` with the options parsed.
template <typename InputWire, typename OutputWire>
int serve(const std::string& program, const NodeOptions& options,
          std::function<std::unique_ptr<Binding<InputWire, OutputWire>>()> make_binding) {
  return run_member(program, [&]() -> std::unique_ptr<Member> {
    return std::make_unique<ComponentNode<InputWire, OutputWire>>(make_binding(), options);
  });
}

// The main of a component's program: parses the shared participant
// options (--help describes them) and serves the binding.
template <typename InputWire, typename OutputWire>
int participant_main(std::int32_t role, int argc, char** argv,
                     std::function<std::unique_ptr<Binding<InputWire, OutputWire>>()> make_binding) {
  const std::string program = role_info(role).program;
  NodeOptions options;
  CLI::App app{program + ": the " + role_name(role) + " participant of a qcar lockstep run over DDS"};
  add_participant_options(app, options);
  app.footer("Example:\n  " + program + " --run lab1     # then: qcar run SCENARIO --attach --run lab1 --out DIR");
  if (const int code = parse_command_line(app, argc, argv); code >= 0) return code;
  return serve(program, options, std::move(make_binding));
}

}  // namespace qcar::dds
