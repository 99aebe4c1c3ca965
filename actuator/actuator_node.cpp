// qcar-actuator: the transport-delay actuator as a DDS participant. Its
// binding: force command U_i in (the one its grant names), applied force
// u_k out.
#include <map>
#include <memory>
#include <optional>

#include "actuator/transport_delay.hpp"
#include "dds/participant_main.hpp"

namespace qcar {
namespace {

class ActuatorBinding final : public dds::Binding<qcar_ForceSample, qcar_ForceSample> {
 public:
  std::int32_t role() const override { return qcar_ROLE_ACTUATOR; }
  void prepare(const Scenario& scenario) override {
    actuator_.emplace(scenario.actuator, scenario.run.step_ns);
    step_ns_ = scenario.run.step_ns;
  }
  std::int64_t lead_steps() const override { return actuator_->lead_steps(); }
  bool pipelines() const override { return actuator_->lead_steps() > 0; }

  std::optional<qcar_ForceSample> act(const qcar_StepGrant& g, const dds::Delivered<qcar_ForceSample>& in) override {
    return dds::force_output(actuator_->apply({g.grant_step, g.sim_time_ns, in.sample.force_n}), in);
  }

  // Pipelining. The consumed commands advance the actuator; an output
  // beyond them comes from a copy stepped on with zero commands, which by
  // the lead cannot reach the outlet in time: the same u_k, bit for bit.
  void consume(const qcar_StepGrant& g, const dds::Delivered<qcar_ForceSample>& in) override {
    applied_[g.grant_step] = actuator_->apply({g.grant_step, g.sim_time_ns, in.sample.force_n});
    last_latency_ns_ = in.latency_ns;
  }
  std::optional<qcar_ForceSample> output(const qcar_StepGrant& g) override {
    ForceSample u;
    if (const auto it = applied_.find(g.grant_step); it != applied_.end()) {
      u = it->second;
    } else {
      TransportDelayActuator ahead = *actuator_;
      for (std::int64_t k = actuator_->next_step(); k <= g.grant_step; ++k)
        u = ahead.apply({k, k * step_ns_, 0.0});
      u.time_ns = g.sim_time_ns;
    }
    applied_.erase(applied_.begin(), applied_.upper_bound(g.grant_step));
    // input_step: the command of this grant (the schedule's, known before
    // it arrives); the latency: of the last command consumed, which is what
    // released this output (docs/protocol.md).
    const dds::Delivered<qcar_ForceSample> named{{}, g.input_step < 0 ? -1 : g.input_step, last_latency_ns_};
    return dds::force_output(u, named);
  }

 private:
  std::optional<TransportDelayActuator> actuator_;
  TimeNs step_ns_ = 0;
  std::map<std::int64_t, ForceSample> applied_;  // consumed, not yet published (pipelining)
  std::int64_t last_latency_ns_ = -1;
};

}  // namespace
}  // namespace qcar

int main(int argc, char** argv) {
  return qcar::dds::participant_main<qcar_ForceSample, qcar_ForceSample>(
      qcar_ROLE_ACTUATOR, argc, argv, [] { return std::make_unique<qcar::ActuatorBinding>(); });
}
