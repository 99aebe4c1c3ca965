// A relay (qcar-link, run.wall_clock_links = "qcar-link"): a participant
// that republishes each sample of one link after the wall-clock delay its
// binding draws, or drops it as lost. It acts on no grant but the END, and
// exits by itself with an error when the orchestrator disappears or nothing
// arrives within --grant-timeout.
#pragma once

#include <cstdint>
#include <cstdio>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "common/errors.hpp"
#include "dds/binding.hpp"
#include "dds/participant.hpp"
#include "dds/wire.hpp"

namespace qcar::dds {

// What a relay declares: its role (its route is the connection it relays,
// dds/connections.hpp) and each sample's delay.
template <typename Wire>
class RelayBinding {
 public:
  virtual ~RelayBinding() = default;
  virtual std::int32_t role() const = 0;
  // From the run configuration (InputError: this run takes no relay).
  virtual void prepare(const Scenario& scenario) = 0;
  // The wall-clock delay (ns) after which a received sample is republished
  // unchanged; nullopt: it is lost.
  virtual std::optional<std::int64_t> forward_delay_ns(const Wire& sample) = 0;
};

template <typename Wire>
class RelayNode final : public Participant {
 public:
  RelayNode(std::unique_ptr<RelayBinding<Wire>> binding, const NodeOptions& options)
      : Participant(binding->role(), options), binding_(std::move(binding)) {}

  ~RelayNode() override {
    if (served_) dds_wait_for_acks(output_writer_, DDS_SECS(1));
  }

  ExitCounts exit_counts() const override {
    return {{"relayed", relayed_}, {"dropped", dropped_}, {"in_flight", static_cast<std::int64_t>(pending_.size())}};
  }

 private:
  void prepare() override {
    binding_->prepare(*scenario_);
    input_ = relay_input_port(role_);
    output_port_ = relay_output_port(role_);
    // Written from this thread, not a listener: a blocking write is fine.
    output_writer_ = partition_.writer(
        partition_.topic(WireType<Wire>::descriptor(), connection_relayed_by(role_).delivered_topic),
        lockstep_qos().get());
    watch_writer(output_writer_);
    input_reader_ =
        partition_.reader(partition_.topic(WireType<Wire>::descriptor(), input_.topic), lockstep_qos().get());
    waiter_.attach_data(input_reader_);
    watch_reader(input_reader_);
  }

  // As a component's: the consumer hears us, the orchestrator our status,
  // and we the producer (docs/protocol.md, "Identity"). The first match
  // still missing, in words; empty once all are.
  std::string unmatched() {
    const std::string consumer = role_info(output_port_.consumer).program;
    const char* delivered = connection_relayed_by(role_).delivered_topic;
    if (!knows_identities()) {  // an old secure PKI: permissions decide who may match
      if (publication_matched(output_writer_) < 1) return consumer + " to read our " + delivered;
      if (publication_matched(status_writer_) < 1) return "the orchestrator to read our status";
      if (subscription_matched(input_reader_) < 1) return "a writer of our input " + std::string(input_.topic);
      return "";
    }
    if (!reaches_all(output_writer_, {peer(output_port_.consumer)})) return consumer + " to read our " + delivered;
    if (!reaches_all(status_writer_, {orchestrator_key_})) return "the orchestrator to read our status";
    if (!hears_writer(input_reader_, peer(input_.producer)))
      return std::string(role_info(input_.producer).program) + "'s writer of our input " + input_.topic;
    return "";
  }

  void await_matches() override {
    const dds_time_t deadline = dds_time() + static_cast<dds_duration_t>(options_.config_timeout_s * 1e9);
    for (std::string what = unmatched(); !what.empty(); what = unmatched()) {
      announce_waiting_for(what);
      wait_until(deadline, ("waiting for " + what).c_str());
    }
  }

  // Republishes each sample unchanged after its wall-clock delay:
  // send_time_ns stays the producer's, so what the receiver measures is the
  // whole path.
  void serve() override {
    const auto idle_timeout = static_cast<dds_duration_t>(options_.grant_timeout_s * 1e9);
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
      take_all<Wire>(input_reader_, [&](const Wire& sample, const dds_sample_info_t&) {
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

  std::unique_ptr<RelayBinding<Wire>> binding_;
  InputPort input_;
  OutputPort output_port_;
  dds_entity_t input_reader_ = 0, output_writer_ = 0;
  // Samples in flight, by wall-clock release time (equal times keep arrival order).
  std::multimap<int64_t, Wire> pending_;
  int64_t relayed_ = 0, dropped_ = 0;
};

// The process main of a relay: serves `binding` with the options parsed.
template <typename Wire>
int serve_relay(const std::string& program, const NodeOptions& options,
                const std::function<std::unique_ptr<RelayBinding<Wire>>()>& make_binding) {
  return run_participant(program, [&]() -> std::unique_ptr<Participant> {
    return std::make_unique<RelayNode<Wire>>(make_binding(), options);
  });
}

}  // namespace qcar::dds
