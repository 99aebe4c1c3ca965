// qcar-actuator: the transport-delay actuator as a participant on
// libqcar-participant (participant/include/qcar/participant.hpp), as an
// outside one would be: force command U_i in (the one its grant names),
// applied force u_k out, pipelined by its lead.
#include <map>
#include <optional>
#include <qcar/participant.hpp>

#include "actuator/transport_delay.hpp"
#include "common/errors.hpp"

int main(int argc, char** argv) {
  using namespace qcar;
  participant::Participant node(QCAR_ROLE_ACTUATOR);
  node.is_bad_input = [](const std::exception& e) { return dynamic_cast<const InputError*>(&e) != nullptr; };
  std::optional<TransportDelayActuator> actuator;
  std::map<std::int64_t, ForceSample> applied;  // consumed, not yet published (pipelining)
  node.on_force([&](const qcar_grant& g, const qcar_force& in) {
    return actuator->apply({g.step, g.time_ns, in.force_n}).force_N;
  });
  node.on_prepare([&](const participant::Config& config) {
    const Scenario scenario = load_scenario_text(config.scenario_toml(), "run configuration");
    actuator.emplace(scenario.actuator, scenario.run.step_ns);
    if (actuator->lead_steps() == 0) return;
    // The consumed commands advance the actuator; an output beyond them is
    // its force ahead with zero commands on (force_ahead()), which by the
    // lead cannot reach the outlet in time: the same u_k, bit for bit.
    node.pipeline_force(
        actuator->lead_steps(),
        [&](const qcar_grant& g, const qcar_force& in) {
          applied[g.step] = actuator->apply({g.step, g.time_ns, in.force_n});
        },
        [&](const qcar_grant& g) {
          const auto it = applied.find(g.step);
          const double u = it != applied.end() ? it->second.force_N : actuator->force_ahead(g.step);
          applied.erase(applied.begin(), applied.upper_bound(g.step));
          return u;
        });
  });
  return node.main(argc, argv);
}
