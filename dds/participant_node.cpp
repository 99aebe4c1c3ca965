#include "dds/participant_node.hpp"

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <atomic>
#include <deque>
#include <exception>
#include <mutex>
#include <functional>
#include <map>
#include <memory>
#include <optional>

#include "actuator/transport_delay.hpp"
#include "common/cli_checks.hpp"
#include "common/errors.hpp"
#include "common/scenario.hpp"
#include "controller/controller.hpp"
#include "orchestrator/lockstep.hpp"
#include "orchestrator/network_link.hpp"
#include "dds/dds_support.hpp"
#include "dds/signals.hpp"
#include "dds/wire.hpp"
#include "orchestrator/recorder.hpp"
#include "plant/plant.hpp"

namespace qcar::dds {
namespace {

struct NodeOptions {
  std::string run_name = "qcar";
  int domain = 0;
  std::string dds_config;
  double config_timeout_s = 30;
  double grant_timeout_s = 120;
  std::string security_dir;  // --secure: DDS Security with this PKI
  std::uint64_t run_id = 0;  // --run-id: join only this orchestrator's run; 0: the one run under the name
  double lease_s = 0;        // --lease; 0: the configuration's
};

dds_duration_t seconds(double s) { return static_cast<dds_duration_t>(s * 1e9); }

template <typename Sample>
struct Buffered {
  Sample sample;
  int64_t latency_ns;    // send to receive, wall clock
  int64_t available_ns;  // when it counts as arrived: on receipt, or later by an injected wall-clock delay
};

// What every process of a run shares (docs/protocol.md, "Participant life
// cycle"): the run configuration, the status reports, the grant topic of its
// role, the orchestrator's presence and bounded waits.
class Member {
 public:
  Member(const Member&) = delete;
  Member& operator=(const Member&) = delete;
  virtual ~Member() {
    // Let the last status reach the orchestrator before leaving.
    dds_wait_for_acks(status_writer_, DDS_SECS(1));
  }

  int run() {
    try {
      await_config();
      prepare();
      report(qcar_STATE_JOINED, "");
      await_matches();
      report(qcar_STATE_READY, "");
      serve();
      served_ = true;
      report(qcar_STATE_EXITING, exit_message());
      return 0;
    } catch (const Interrupted& e) {
      report(qcar_STATE_EXITING, e.what());
      log("%s", e.what());
      return 128 + e.signal;
    } catch (const InputError& e) {
      report(qcar_STATE_ERROR, e.what());
      log("error: %s", e.what());
      return 2;
    } catch (const std::exception& e) {
      report(qcar_STATE_ERROR, e.what());
      log("error: %s", e.what());
      return 1;
    }
  }

 protected:
  Member(int32_t role, const NodeOptions& options)
      : role_(role),
        options_(options),
        participant_(options.domain,
                     secured_config(with_lease(select_config(options.dds_config), options.lease_s),
                                    options.security_dir, identity_of(role)),
                     partition_for(options.run_name)),
        waiter_(participant_),
        guard_(check(dds_create_guardcondition(participant_.handle()), "dds_create_guardcondition")) {
    config_reader_ = participant_.reader(participant_.topic(&qcar_RunConfig_desc, kRunConfigTopic),
                                         run_config_qos().get());
    const dds_entity_t status_topic = participant_.topic(&qcar_ParticipantStatus_desc, kStatusTopic);
    status_writer_ = participant_.writer(status_topic, status_qos().get());
    // The other participants' statuses carry their GUIDs: matching is by
    // identity, not by count (docs/protocol.md, "Identity").
    try {
      status_reader_ = participant_.reader(status_topic, status_qos().get());
    } catch (const DdsError& e) {
      // A secure run whose PKI predates identity matching: permissions keep
      // strangers out, so counting the matches is safe there.
      status_reader_ = -1;
      log("warning: cannot read qcar_status (%s): matching by count; run deploy/security/make-pki.sh DIR again",
          e.what());
    }
    grant_reader_ =
        participant_.reader(participant_.topic(&qcar_StepGrant_desc, step_grant_topic(role_)), lockstep_qos().get());
    waiter_.attach_data(config_reader_);
    waiter_.attach_data(grant_reader_);
    watch_reader(grant_reader_);
    watch_writer(status_writer_);
    if (status_reader_ > 0) waiter_.attach_data(status_reader_);
    waiter_.attach_guard(guard_);
  }

  // After the configuration: build what the role needs from scenario_.
  virtual void prepare() = 0;
  // Until every writer has the readers the protocol gives it.
  virtual void await_matches() = 0;
  // Until ACTION_END.
  virtual void serve() = 0;
  virtual std::string exit_message() const { return ""; }

  // A writer or reader whose matched-status change should wake the waits.
  // wake_by() reads (and so resets) each one's status: a status left
  // triggered makes every later wait return at once, and the main thread
  // then spun against the listeners (a stranger's writer matching our input
  // reader slowed a run five-fold, issue #12).
  void watch_writer(dds_entity_t writer) {
    waiter_.attach_status(writer, DDS_PUBLICATION_MATCHED_STATUS);
    watched_writers_.push_back(writer);
  }
  void watch_reader(dds_entity_t reader) {
    waiter_.attach_status(reader, DDS_SUBSCRIPTION_MATCHED_STATUS);
    watched_readers_.push_back(reader);
  }

  template <typename... Args>
  void log(const char* format, Args... args) const {
    std::fprintf(stderr, "qcar-%s: ", role_name(role_));
    std::fprintf(stderr, format, args...);
    std::fprintf(stderr, "\n");
  }

  // One waitset wake-up, bounded by `deadline` (absolute, dds_time()).
  void wait_until(dds_time_t deadline, const char* what) {
    wake_by(deadline);
    if (dds_time() >= deadline) throw std::runtime_error(std::string("timed out ") + what);
  }

  // One waitset wake-up, at the latest at `deadline`; checks for signals and
  // for the orchestrator leaving.
  void wake_by(dds_time_t deadline) {
    const dds_time_t now = dds_time();
    const dds_time_t until = announcing_ ? std::min(deadline, next_announcement_) : deadline;
    if (now < until) waiter_.wait(until - now);
    if (announcing_ && dds_time() >= next_announcement_) report(announced_state_, "");
    bool triggered = false;
    dds_take_guardcondition(guard_, &triggered);
    if (terminating_signal() != 0) throw Interrupted(terminating_signal());
    const int32_t grant_writers = subscription_matched(grant_reader_);
    if (grant_writers > 0) orchestrator_seen_ = true;
    if (orchestrator_seen_ && grant_writers == 0)
      throw std::runtime_error("the orchestrator disappeared (its grant writer is gone)");
    for (dds_entity_t writer : watched_writers_) publication_matched(writer);  // resets the status trigger
    for (dds_entity_t reader : watched_readers_) subscription_matched(reader);
    refresh_peers();
  }

  // The run configuration of our run name. Two different ones mean two
  // orchestrators share the name: join neither (docs/protocol.md, "Run names").
  void await_config() {
    const dds_time_t deadline = dds_time() + seconds(options_.config_timeout_s);
    std::map<uint64_t, std::string> seen;  // run id -> scenario
    while (seen.empty()) {
      take_all<qcar_RunConfig>(config_reader_, [&](const qcar_RunConfig& c, const dds_sample_info_t& info) {
        if (options_.run_id != 0 && c.run_id != options_.run_id) return;
        seen.emplace(c.run_id, c.scenario_toml != nullptr ? c.scenario_toml : "");
        orchestrator_keys_[c.run_id] = writer_participant(config_reader_, info.publication_handle);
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
      throw std::runtime_error(what);
    }
    run_id_ = seen.begin()->first;
    orchestrator_key_ = orchestrator_keys_[run_id_];
    if (orchestrator_key_.empty()) throw std::runtime_error("cannot identify the orchestrator's participant");
    // The orchestrator repeats the configuration until everyone has joined:
    // the repeats must not wake us (keep-last 1 holds at most one of them).
    waiter_.detach_data(config_reader_);
    ScenarioValues values;
    load_toml_text(values, seen.begin()->second, "run configuration");
    scenario_ = std::make_unique<Scenario>(resolve(values));
    log("joined run '%s' (run id %016llx)", options_.run_name.c_str(), static_cast<unsigned long long>(run_id_));
  }

  // A sample with a non-finite value ends the run with an error naming it.
  template <typename Wire>
  static void require_finite(const Wire& sample, const char* what) {
    const std::string bad = first_non_finite(sample);
    if (!bad.empty())
      throw std::runtime_error(std::string(what) + " for step " + std::to_string(sample.sample_step) +
                               " has a non-finite value: " + bad);
  }

  // JOINED and READY are repeated until the run starts (see
  // docs/protocol.md): a lost announcement must not stall the start.
  void stop_announcing() { announcing_ = false; }

  void report(int32_t state, const std::string& message) {
    const std::lock_guard<std::mutex> lock(state_mutex_);
    announcing_ = state == qcar_STATE_JOINED || state == qcar_STATE_READY;
    announced_state_ = state;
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
    if (dds_get_guid(participant_.handle(), &guid) == DDS_RETCODE_OK) std::copy(guid.v, guid.v + 16, s.guid);
    copy_bounded(s.host, host_name());
    copy_bounded(s.message, message);
    s.rejected_wrong_run = rejected_.wrong_run;
    s.rejected_duplicate = rejected_.duplicate;
    s.rejected_stale = rejected_.stale;
    s.rejected_unexpected = rejected_.unexpected;
    // Best effort: a failure to report must not hide the original error.
    dds_write(status_writer_, &s);
  }

  // The GUID (as statuses carry it) of the participant that wrote a sample
  // `reader` received; empty when that writer is gone.
  static std::string writer_participant(dds_entity_t reader, dds_instance_handle_t writer) {
    std::string key;
    if (dds_builtintopic_endpoint_t* e = dds_get_matched_publication_data(reader, writer)) {
      key = hex_guid(e->participant_key.v);
      dds_builtintopic_free_endpoint(e);
    }
    return key;
  }

  // Takes the statuses that have arrived (each wake-up does: a sample left
  // unread would keep the waitset triggered) and notes each role's GUID.
  void refresh_peers() {
    if (status_reader_ < 0) return;
    const std::lock_guard<std::mutex> lock(peers_mutex_);
    take_all<qcar_ParticipantStatus>(status_reader_, [&](const qcar_ParticipantStatus& st, const dds_sample_info_t&) {
      // Kept by run (ours may not be known yet). The first GUID a role
      // reports stands: a later claim to the role cannot replace it.
      if (st.role != role_ && peers_.size() < 1024) peers_.emplace(std::make_pair(st.run_id, st.role), hex_guid(st.guid));
    });
  }

  // The GUID each role of our run reported; empty until it has.
  std::string peer(int32_t role) {
    refresh_peers();
    const std::lock_guard<std::mutex> lock(peers_mutex_);
    const auto it = peers_.find({run_id_, role});
    return it == peers_.end() ? std::string() : it->second;
  }

  // Whether `writer` has matched a reader of every participant in `keys`.
  static bool reaches(dds_entity_t writer, const std::vector<std::string>& keys) {
    dds_instance_handle_t handles[64];
    const dds_return_t n = dds_get_matched_subscriptions(writer, handles, 64);
    std::vector<std::string> matched;
    for (dds_return_t i = 0; i < std::min<dds_return_t>(n, 64); ++i)
      if (dds_builtintopic_endpoint_t* e = dds_get_matched_subscription_data(writer, handles[i])) {
        matched.push_back(hex_guid(e->participant_key.v));
        dds_builtintopic_free_endpoint(e);
      }
    for (const auto& key : keys)
      if (key.empty() || std::find(matched.begin(), matched.end(), key) == matched.end()) return false;
    return true;
  }

  // Whether `reader` has matched a writer of participant `key`.
  static bool hears(dds_entity_t reader, const std::string& key) {
    if (key.empty()) return false;
    dds_instance_handle_t handles[64];
    const dds_return_t n = dds_get_matched_publications(reader, handles, 64);
    for (dds_return_t i = 0; i < std::min<dds_return_t>(n, 64); ++i)
      if (writer_participant(reader, handles[i]) == key) return true;
    return false;
  }

  int32_t role_;
  NodeOptions options_;
  Participant participant_;
  Waiter waiter_;
  dds_entity_t guard_;
  SignalGuard signal_guard_{guard_, false};
  dds_entity_t config_reader_ = 0, status_writer_ = 0, status_reader_ = 0, grant_reader_ = 0;
  std::map<uint64_t, std::string> orchestrator_keys_;  // run id -> GUID of the config's writer
  std::string orchestrator_key_;
  std::mutex peers_mutex_;  // peers_ and status_reader_: the listeners check matches too
  std::map<std::pair<uint64_t, int32_t>, std::string> peers_;  // (run id, role) -> GUID
  std::vector<dds_entity_t> watched_writers_, watched_readers_;
  uint64_t run_id_ = 0;
  bool orchestrator_seen_ = false;
  std::unique_ptr<Scenario> scenario_;
  int64_t last_step_ = -1;
  uint64_t status_seq_ = 0;
  // The run ended normally: the last outputs are worth waiting for. After a
  // failure a dead reader would hold the wait until its lease expires.
  bool served_ = false;
  RejectedSamples rejected_;
  static constexpr dds_duration_t kAnnouncementPeriod = DDS_MSECS(500);
  // Guards what the listener thread and this one share (last_step_,
  // rejected_ and the role's own state).
  std::mutex state_mutex_;
  std::atomic<bool> announcing_{false};
  int32_t announced_state_ = 0;
  dds_time_t next_announcement_ = 0;
};

// The plant, controller or actuator: acts on step grants, each on the input
// sample the grant names.
class Node final : public Member {
 public:
  Node(int32_t role, const NodeOptions& options) : Member(role, options) {
    const dds_entity_t output = participant_.topic(
        role == qcar_ROLE_PLANT ? &qcar_SensorSample_desc : &qcar_ForceSample_desc,
        role == qcar_ROLE_PLANT ? kSensorTopic : role == qcar_ROLE_CONTROLLER ? kForceCommandTopic : kAppliedForceTopic);
    // A write never blocks: it happens in the receive thread (see serve()),
    // which must stay free to take the acknowledgements a blocked writer
    // waits for. A write the history cannot take yet is parked instead.
    const Qos qos = lockstep_qos();
    dds_qset_reliability(qos.get(), DDS_RELIABILITY_RELIABLE, 0);
    output_writer_ = participant_.writer(output, qos.get());
    watch_writer(output_writer_);
  }

  ~Node() override {
    if (served_) dds_wait_for_acks(output_writer_, DDS_SECS(1));
  }

  std::string exit_message() const override {
    if (parked_writes_ == 0) return "";
    return "held back " + std::to_string(parked_writes_) +
           " output(s) until their readers had acknowledged enough (the writer's history was full)";
  }

 private:
  // The input reader is created only now: with qcar-link relays the
  // controller and the actuator read what the relay republishes.
  void prepare() override {
    const bool relayed = scenario_->run.link_processes;
    const char* input = role_ == qcar_ROLE_PLANT        ? kAppliedForceTopic
                        : role_ == qcar_ROLE_CONTROLLER ? (relayed ? kSensorDeliveredTopic : kSensorTopic)
                                                        : (relayed ? kForceCommandDeliveredTopic : kForceCommandTopic);
    input_reader_ = participant_.reader(
        participant_.topic(role_ == qcar_ROLE_CONTROLLER ? &qcar_SensorSample_desc : &qcar_ForceSample_desc, input),
        lockstep_qos().get());
    waiter_.attach_data(input_reader_);
    watch_reader(input_reader_);
    const TimeNs step_ns = scenario_->run.step_ns;
    ideal_links_ = scenario_->network.sensor.ideal() && scenario_->network.command.ideal();
    switch (role_) {
      case qcar_ROLE_PLANT: plant_ = std::make_unique<QuarterCarPlant>(*scenario_); break;
      case qcar_ROLE_CONTROLLER:
        controller_ = make_controller(*scenario_);
        use_link(scenario_->network.sensor);
        break;
      default:
        actuator_ = std::make_unique<TransportDelayActuator>(scenario_->actuator, step_ns);
        use_link(scenario_->network.command);
    }
  }


  void use_link(const NetworkLinkConfig& link) {
    const TimeNs step_ns = scenario_->run.step_ns;
    retention_steps_ = link.max_delay_ns / step_ns + 1;
    hold_on_missing_ = link.hold_on_missing;
    if (scenario_->run.realtime && !scenario_->run.link_processes) {
      wall_link_.emplace(link, step_ns);
      wall_link_delay_ns_ = link.delay_ns;
      wall_link_max_delay_ns_ = link.max_delay_ns;
    }
  }

  // Whose samples we take, and who takes ours (with qcar-link relays, the
  // relay of the link in between).
  int32_t producer_role() const {
    const bool relayed = scenario_->run.link_processes;
    return role_ == qcar_ROLE_PLANT        ? qcar_ROLE_ACTUATOR
           : role_ == qcar_ROLE_CONTROLLER ? (relayed ? qcar_ROLE_SENSOR_LINK : qcar_ROLE_PLANT)
                                           : (relayed ? qcar_ROLE_COMMAND_LINK : qcar_ROLE_CONTROLLER);
  }
  int32_t consumer_role() const {
    const bool relayed = scenario_->run.link_processes;
    return role_ == qcar_ROLE_PLANT        ? (relayed ? qcar_ROLE_SENSOR_LINK : qcar_ROLE_CONTROLLER)
           : role_ == qcar_ROLE_CONTROLLER ? (relayed ? qcar_ROLE_COMMAND_LINK : qcar_ROLE_ACTUATOR)
                                           : qcar_ROLE_PLANT;
  }

  // Writers write only once the readers of the protocol's participants have
  // matched them, by identity: our output reaches the consumer and the
  // orchestrator, our status reaches the orchestrator, and our input reader
  // knows the producer's writer (a volatile reader drops what a writer sent
  // before the reader matched it). Any number of other readers (an observer,
  // a stranger) neither counts nor is needed (docs/protocol.md, "Identity").
  bool matched() {
    if (status_reader_ < 0)  // no statuses to learn identities from (an old secure PKI)
      return publication_matched(output_writer_) >= 2 && publication_matched(status_writer_) >= 1 &&
             subscription_matched(input_reader_) >= 1;
    const std::string consumer = peer(consumer_role()), producer = peer(producer_role());
    return reaches(output_writer_, {consumer, orchestrator_key_}) && reaches(status_writer_, {orchestrator_key_}) &&
           hears(input_reader_, producer);
  }
  void await_matches() override {
    const dds_time_t deadline = dds_time() + seconds(options_.config_timeout_s);
    while (!matched()) wait_until(deadline, "waiting for the other participants to match our writers");
  }

  // The steps are taken in Cyclone's receive thread, in the data-available
  // listeners of the grant and input readers: each hop of a step then costs
  // one thread hand-off fewer. This thread only watches signals, the
  // orchestrator leaving and the grant timeout, finishes what the listeners
  // cannot do there (re-checking matches, a write that has to wait), and
  // reports what they ended with.
  void serve() override {
    waiter_.detach_data(grant_reader_);
    waiter_.detach_data(input_reader_);
    {
      const std::lock_guard<std::mutex> lock(state_mutex_);
      last_activity_ = dds_time();
    }
    const ListenerScope listening(this, {grant_reader_, input_reader_});
    on_data_available(0, this);  // what arrived before the listeners
    for (;;) {
      dds_time_t deadline = 0;
      bool recheck = false, parked = false, unparked = false;
      int64_t last = -1;
      {
        const std::lock_guard<std::mutex> lock(state_mutex_);
        if (failure_) std::rethrow_exception(failure_);
        if (ended_) return;
        deadline = last_activity_ + seconds(options_.grant_timeout_s);
        recheck = recheck_matches_;
        last = last_step_;
        if (parked_output_) {
          const dds_return_t rc = parked_output_();
          if (rc != DDS_RETCODE_TIMEOUT) check(rc, "dds_write");
          if (rc == DDS_RETCODE_OK) parked_output_ = nullptr;
          parked = parked_output_ != nullptr;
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
          throw std::runtime_error(what);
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
        throw std::runtime_error(what);
      }
      wake_by(deadline);
    }
  }

  // Sets, and on leaving removes, the data-available listener of readers;
  // removing one waits for a callback in progress.
  class ListenerScope {
   public:
    ListenerScope(Node* node, std::vector<dds_entity_t> readers) : readers_(std::move(readers)) {
      dds_listener_t* listener = dds_create_listener(node);
      dds_lset_data_available(listener, &Node::on_data_available);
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
    Node& node = *static_cast<Node*>(arg);
    const std::lock_guard<std::mutex> lock(node.state_mutex_);
    if (node.failure_ || node.ended_) return;
    try {
      node.act_while_ready();
    } catch (...) {
      node.failure_ = std::current_exception();
    }
    if (node.failure_ || node.ended_) dds_set_guardcondition(node.guard_, true);
  }

  // Takes what has arrived and acts on every grant whose input is there, in
  // order. Called with state_mutex_ held.
  void act_while_ready() {
    if (parked_output_) return;  // serve() writes it first: outputs keep their order
    take_all<qcar_StepGrant>(grant_reader_, [&](const qcar_StepGrant& g, const dds_sample_info_t&) {
      if (g.run_id == run_id_ && g.role == role_) grants_.push_back(g);
    });
    drain_inputs();
    while (!grants_.empty() && input_ready(grants_.front())) {
      const qcar_StepGrant grant = grants_.front();
      grants_.pop_front();
      stop_announcing();  // a grant: the orchestrator has seen us READY
      last_activity_ = dds_time();
      if (grant.action == qcar_ACTION_END) {
        ended_ = true;
        return;
      }
      // The first write checks the matches again: a stale reader (another
      // run's process in the partition) may have counted at READY and left.
      if (!matches_rechecked_ && !matched()) {
        grants_.push_front(grant);
        recheck_matches_ = true;
        dds_set_guardcondition(guard_, true);
        return;
      }
      matches_rechecked_ = true;
      act(grant);
      if (parked_output_) {
        dds_set_guardcondition(guard_, true);
        return;
      }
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
    const int64_t oldest = last_step_ + 1 - retention_steps_;
    const int64_t newest = scenario_->run.realtime ? scenario_->run.steps()
                           : ideal_links_          ? last_step_ + 1
                                                   : last_step_ + 2 + scenario_->run.lookahead_steps;
    const auto take = [&](auto& buffer, const auto& s, const dds_sample_info_t& info) {
      // Only the producer's writer is heard (docs/protocol.md, "Identity"):
      // a stranger's well-formed sample within the window would be used.
      if (s.run_id == run_id_ && !from_producer(info.publication_handle)) return void(++rejected_.unexpected);
      // What may not be used is dropped and counted (docs/protocol.md, "Untrusted samples").
      if (!rejected_.admit(s.run_id == run_id_, buffer.count(s.sample_step) > 0 || s.sample_step == held_step_,
                           s.sample_step, oldest, newest))
        return;
      require_finite(s, "a received sample");
      if (const auto at = arrival(now)) buffer[s.sample_step] = {from_wire(s), now - s.send_time_ns, *at};
    };
    if (role_ == qcar_ROLE_CONTROLLER)
      take_all<qcar_SensorSample>(input_reader_, [&](const qcar_SensorSample& s, const dds_sample_info_t& info) {
        take(sensors_, s, info);
      });
    else
      take_all<qcar_ForceSample>(input_reader_, [&](const qcar_ForceSample& s, const dds_sample_info_t& info) {
        take(forces_, s, info);
      });
  }

  // Whether a writer belongs to our producer's participant; kept per writer.
  bool from_producer(dds_instance_handle_t writer) {
    const auto known = input_writers_.find(writer);
    if (known != input_writers_.end()) return known->second;
    if (status_reader_ < 0) return true;  // as matched(): permissions decide who writes
    const std::string key = writer_participant(input_reader_, writer);
    const bool ok = !key.empty() && key == peer(producer_role());
    if (!key.empty()) input_writers_[writer] = ok;  // not cached when the writer is already gone
    return ok;
  }

  bool input_ready(const qcar_StepGrant& g) const {
    if (g.input_step < 0 || g.input_step == held_step_) return true;
    return role_ == qcar_ROLE_CONTROLLER ? sensors_.count(g.input_step) > 0 : forces_.count(g.input_step) > 0;
  }

  // The sample a grant names: -1 is zero (the equilibrium); kNewestArrived
  // (real time) is the newest that has arrived by now; a sample held from
  // an earlier step is kept even after it left the buffer. `used` is the
  // step stamp taken (-1: zero).
  template <typename Sample>
  Buffered<Sample> consume(std::map<int64_t, Buffered<Sample>>& buffer, Buffered<Sample>& held, int64_t grant_step,
                           int64_t input_step, int64_t& used) {
    // Samples older than the link's longest delay can no longer be delivered fresh.
    buffer.erase(buffer.begin(), buffer.lower_bound(grant_step - retention_steps_));
    used = input_step;
    if (input_step == kNewestArrived) {
      const int64_t now = wall_clock_ns();
      auto newest = buffer.end();
      for (auto it = buffer.begin(); it != buffer.end() && it->first <= grant_step; ++it)
        if (it->second.available_ns <= now) newest = it;
      if (newest != buffer.end() && newest->first > held_step_) {
        held = newest->second;
        held_step_ = newest->first;
      } else if (!hold_on_missing_ || held_step_ < 0) {
        used = -1;
        return Buffered<Sample>{Sample{}, -1, 0};
      }
      used = held_step_;
      return held;
    }
    if (input_step < 0) return Buffered<Sample>{Sample{}, -1, 0};
    if (input_step != held_step_) {
      const auto it = buffer.find(input_step);
      if (it == buffer.end())
        throw std::runtime_error("grant for step " + std::to_string(grant_step) + " names input step " +
                                 std::to_string(input_step) + ", which was never received");
      held = it->second;
      held_step_ = input_step;
    }
    return held;
  }

  // Grants come from the network: a wrong one is an error to report, not a
  // broken invariant of the component.
  void check_grant(const qcar_StepGrant& g) const {
    const bool action_of_role =
        role_ == qcar_ROLE_PLANT ? g.action == qcar_ACTION_PLANT_SAMPLE || g.action == qcar_ACTION_PLANT_ADVANCE
        : role_ == qcar_ROLE_CONTROLLER ? g.action == qcar_ACTION_CONTROLLER_COMMAND
                                        : g.action == qcar_ACTION_ACTUATOR_APPLY;
    if (!action_of_role)
      throw std::runtime_error("step grant with action " + std::to_string(g.action) + ", which the " +
                               role_name(role_) + " does not perform");
    const int64_t expected = role_ == qcar_ROLE_PLANT ? plant_->step() : last_step_ + 1;
    if (g.grant_step != expected)
      throw std::runtime_error("step grant for step " + std::to_string(g.grant_step) + " (action " +
                               std::to_string(g.action) + ") out of order: expected step " + std::to_string(expected));
  }

  void act(const qcar_StepGrant& g) {
    check_grant(g);
    last_step_ = g.grant_step;
    const TimeNs t = g.sim_time_ns;
    switch (g.action) {
      case qcar_ACTION_PLANT_SAMPLE: {
        qcar_SensorSample out{};
        to_wire(plant_->sample(g.grant_step), out);
        out.input_step = last_input_step_;
        out.input_latency_ns = last_input_latency_ns_;
        publish(out);
        break;
      }
      case qcar_ACTION_PLANT_ADVANCE: {
        int64_t used = -1;
        const auto in = consume(forces_, held_force_, g.grant_step, g.input_step, used);
        plant_->advance({g.grant_step, t, in.sample.force_N});
        last_input_step_ = used;
        last_input_latency_ns_ = in.latency_ns;
        break;
      }
      case qcar_ACTION_CONTROLLER_COMMAND: {
        int64_t used = -1;
        auto in = consume(sensors_, held_sensor_, g.grant_step, g.input_step, used);
        in.sample.step = g.grant_step;  // the state of input_step, used at this step
        in.sample.time_ns = t;
        publish_force(controller_->command(in.sample), used, in.latency_ns);
        break;
      }
      case qcar_ACTION_ACTUATOR_APPLY: {
        int64_t used = -1;
        const auto in = consume(forces_, held_force_, g.grant_step, g.input_step, used);
        publish_force(actuator_->apply({g.grant_step, t, in.sample.force_N}), used, in.latency_ns);
        break;
      }
      default:
        QCAR_DEMAND(false);  // check_grant() admits only the actions above
    }
  }

  void publish_force(const ForceSample& f, int64_t input_step, int64_t latency_ns) {
    qcar_ForceSample out{};
    to_wire(f, out);
    out.input_step = input_step;
    out.input_latency_ns = latency_ns;
    publish(out);
  }

  template <typename Wire>
  void publish(Wire& out) {
    out.run_id = run_id_;
    require_finite(out, "its output");
    out.seq_no = ++output_seq_;
    out.send_time_ns = wall_clock_ns();
    const dds_return_t rc = dds_write(output_writer_, &out);
    if (rc == DDS_RETCODE_TIMEOUT) {
      parked_output_ = [this, out] { return dds_write(output_writer_, &out); };
      ++parked_writes_;
    } else
      check(rc, "dds_write");
  }

  dds_entity_t input_reader_ = 0, output_writer_ = 0;
  std::unique_ptr<QuarterCarPlant> plant_;
  std::unique_ptr<Controller> controller_;
  std::unique_ptr<TransportDelayActuator> actuator_;
  std::deque<qcar_StepGrant> grants_;
  // Shared by the listeners and serve(), under state_mutex_.
  bool ended_ = false;
  bool recheck_matches_ = false, matches_rechecked_ = false;
  std::function<dds_return_t()> parked_output_;  // a write the writer's history could not take yet
  int64_t parked_writes_ = 0;
  std::exception_ptr failure_;
  dds_time_t last_activity_ = 0;
  std::map<int64_t, Buffered<SensorSample>> sensors_;
  std::map<int64_t, Buffered<ForceSample>> forces_;
  Buffered<SensorSample> held_sensor_{};
  Buffered<ForceSample> held_force_{};
  int64_t held_step_ = -1;
  int64_t retention_steps_ = 1;
  bool ideal_links_ = true;
  bool hold_on_missing_ = true;
  std::optional<NetworkLink> wall_link_;  // real-time pacing, applied here (not by a qcar-link)
  TimeNs wall_link_delay_ns_ = 0, wall_link_max_delay_ns_ = 0;
  int64_t last_input_step_ = -1;
  int64_t last_input_latency_ns_ = -1;
  uint64_t output_seq_ = 0;
  std::map<dds_instance_handle_t, bool> input_writers_;  // from_producer()'s answers
};

// qcar-link: relays one link's samples after a wall-clock delay drawn from
// the link's model (network.<link>.*), or drops them as lost. Samples are
// republished unchanged: send_time_ns stays the producer's, so what the
// receiver measures is the whole path.
template <typename Wire>
class LinkRelay final : public Member {
 public:
  LinkRelay(int32_t role, const NodeOptions& options) : Member(role, options) {
    const bool sensor = role == qcar_ROLE_SENSOR_LINK;
    const dds_topic_descriptor_t* type = sensor ? &qcar_SensorSample_desc : &qcar_ForceSample_desc;
    input_reader_ = participant_.reader(participant_.topic(type, sensor ? kSensorTopic : kForceCommandTopic),
                                        lockstep_qos().get());
    output_writer_ = participant_.writer(
        participant_.topic(type, sensor ? kSensorDeliveredTopic : kForceCommandDeliveredTopic), lockstep_qos().get());
    waiter_.attach_data(input_reader_);
    watch_reader(input_reader_);
    watch_writer(output_writer_);
  }

  ~LinkRelay() override {
    if (served_) dds_wait_for_acks(output_writer_, DDS_SECS(1));
  }

 private:
  void prepare() override {
    if (!scenario_->run.link_processes)
      throw InputError("the run does not use qcar-link relays (run.wall_clock_links = \"receiver\")");
    const NetworkLinkConfig& config =
        role_ == qcar_ROLE_SENSOR_LINK ? scenario_->network.sensor : scenario_->network.command;
    link_.emplace(config, scenario_->run.step_ns);
    delay_s_ = to_seconds(config.delay_ns);
    max_delay_s_ = to_seconds(config.max_delay_ns);
  }

  void await_matches() override {
    const dds_time_t deadline = dds_time() + seconds(options_.config_timeout_s);
    while (subscription_matched(input_reader_) < 1 || publication_matched(output_writer_) < 1 ||
           publication_matched(status_writer_) < 1)
      wait_until(deadline, "waiting for the producer and the receiver of the link to match");
  }

  void serve() override {
    dds_time_t idle_deadline = dds_time() + seconds(options_.grant_timeout_s);
    for (;;) {
      bool end = false;
      take_all<qcar_StepGrant>(grant_reader_, [&](const qcar_StepGrant& g, const dds_sample_info_t&) {
        if (g.run_id != run_id_ || g.role != role_) return;
        if (g.action != qcar_ACTION_END)
          throw std::runtime_error("step grant with action " + std::to_string(g.action) +
                                   ", which a link does not perform");
        end = true;
      });
      if (end) return;
      const int64_t now = wall_clock_ns();
      take_all<Wire>(input_reader_, [&](const Wire& sample, const dds_sample_info_t&) {
        if (sample.run_id != run_id_) return void(++rejected_.wrong_run);
        stop_announcing();  // samples flow: the run has started
        idle_deadline = dds_time() + seconds(options_.grant_timeout_s);
        last_step_ = sample.sample_step;
        const LinkDraw d = link_->draw();
        const double delay_s = delay_s_ + d.extra_delay_s;
        if (d.lost || delay_s > max_delay_s_) {
          ++dropped_;
          return;
        }
        pending_.emplace(now + static_cast<int64_t>(delay_s * scenario_->run.realtime_scale * 1e9), sample);
      });
      while (!pending_.empty() && pending_.begin()->first <= wall_clock_ns()) {
        check(dds_write(output_writer_, &pending_.begin()->second), "dds_write");
        pending_.erase(pending_.begin());
        ++relayed_;
      }
      if (dds_time() >= idle_deadline) {
        char what[96];
        std::snprintf(what, sizeof what, "timed out after %.3g s without a sample or the end of the run",
                      options_.grant_timeout_s);
        throw std::runtime_error(what);
      }
      wake_by(pending_.empty() ? idle_deadline : std::min<dds_time_t>(idle_deadline, pending_.begin()->first));
    }
  }

  std::string exit_message() const override {
    return "relayed " + std::to_string(relayed_) + " samples, dropped " + std::to_string(dropped_) +
           (pending_.empty() ? "" : ", " + std::to_string(pending_.size()) + " still in flight at the end");
  }

  dds_entity_t input_reader_ = 0, output_writer_ = 0;
  std::optional<NetworkLink> link_;
  double delay_s_ = 0, max_delay_s_ = 0;
  std::multimap<int64_t, Wire> pending_;  // by wall-clock release time; equal times keep arrival order
  int64_t relayed_ = 0, dropped_ = 0;
};

// The command line every process of a run shares.
void add_common_options(CLI::App& app, NodeOptions& options) {
  // envname: a value from the environment passes the same checks as one given as an option.
  app.add_option("--run", options.run_name,
                 "Run name to join (partition qcar.NAME): 1-64 letters, digits, '.', '_', '-'; env QCAR_RUN")
      ->envname("QCAR_RUN")
      ->check(run_name_validator())
      ->capture_default_str();
  app.add_option("--domain", options.domain, "DDS domain id; env QCAR_DOMAIN")
      ->envname("QCAR_DOMAIN")
      ->check(CLI::Range(0, 230))
      ->capture_default_str();
  app.add_option("--dds-config", options.dds_config,
                 "Cyclone DDS XML file; env QCAR_DDS_CONFIG; default: the compiled-in loopback configuration");
  app.add_option_function<std::string>(
         "--run-id",
         [&options](const std::string& hex) {
           char* end = nullptr;
           options.run_id = std::strtoull(hex.c_str(), &end, 16);
           if (hex.empty() || *end != '\0' || options.run_id == 0)
             throw CLI::ValidationError("--run-id", "'" + hex + "' is not a non-zero hexadecimal run id");
         },
         "Join only the run with this id (hex, as qcar run passes it to the participants it starts)")
      ->option_text("HEX");
  app.add_option("--lease", options.lease_s,
                 "DDS participant lease in seconds: how long this process may be silent before the others count "
                 "it lost (default: the configuration's, 1 s compiled in)")
      ->check(seconds_validator(0.1, 3600));
  app.add_option("--config-timeout", options.config_timeout_s, "Seconds to wait for the run configuration")
      ->check(seconds_validator(0.001, kMaxTimeoutS))
      ->capture_default_str();
  app.add_option("--grant-timeout", options.grant_timeout_s, "Seconds without a step grant before giving up")
      ->check(seconds_validator(0.001, kMaxTimeoutS))
      ->capture_default_str();
  app.add_option("--secure", options.security_dir,
                 "DDS Security: authenticate, access-control and encrypt with the PKI in DIR "
                 "(deploy/security/make-pki.sh DIR)")
      ->option_text("DIR");
}

int run_member(const std::string& name, const std::function<std::unique_ptr<Member>()>& make) {
  std::unique_ptr<Member> member;
  int code = 0;
  try {
    member = make();
    code = member->run();
  } catch (const InputError& e) {
    std::fprintf(stderr, "%s: error: %s\n", name.c_str(), e.what());
    code = 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", name.c_str(), e.what());
    code = 1;
  }
  leave_dds_within(kTeardownDeadline, name, code, [&] { member.reset(); });
  return code;
}

}  // namespace

int participant_main(int32_t role, int argc, char** argv) {
  NodeOptions options;
  const std::string name = std::string("qcar-") + role_name(role);
  CLI::App app{name + ": the " + role_name(role) + " participant of a qcar lockstep run over DDS"};
  add_common_options(app, options);
  app.footer("Example:\n  " + name + " --run lab1     # then: qcar run SCENARIO --attach --run lab1 --out DIR");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  return run_member(name, [&] { return std::make_unique<Node>(role, options); });
}

int link_main(int argc, char** argv) {
  NodeOptions options;
  std::string link;
  CLI::App app{
      "qcar-link: relays one network link of a real-time qcar run (run.wall_clock_links = \"qcar-link\"), "
      "republishing each sample after the wall-clock delay its network.<link>.* model draws"};
  app.add_option("--link", link, "Which link: sensor (plant -> controller) or command (controller -> actuator)")
      ->required()
      ->check(CLI::IsMember({"sensor", "command"}));
  add_common_options(app, options);
  app.footer(
      "Example:\n  qcar-link --link command --run lab1   # then: qcar run SCENARIO --attach --run lab1 --set "
      "run.pacing=realtime --set run.wall_clock_links=qcar-link --out DIR");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  return run_member("qcar-link", [&]() -> std::unique_ptr<Member> {
    if (link == "sensor") return std::make_unique<LinkRelay<qcar_SensorSample>>(qcar_ROLE_SENSOR_LINK, options);
    return std::make_unique<LinkRelay<qcar_ForceSample>>(qcar_ROLE_COMMAND_LINK, options);
  });
}

}  // namespace qcar::dds
