#include "common/run_graph.hpp"

#include "common/errors.hpp"

namespace qcar::graph {
namespace {

struct StageRow {
  std::int32_t role;
  std::int32_t action;
  const char* input;    // a connection's name; nullptr: none
  const char* output;
  bool between_rows = false;
};

}  // namespace

const std::vector<Role>& roles() {
  static const std::vector<Role> table = {
      {kOrchestrator, "orchestrator", "qcar run", "orchestrator", "", "", ""},
      {kPlant, "plant", "qcar-plant", "plant", "qcar_grant_plant", "qcar_records_plant", "qcar_grants_plant"},
      {kController, "controller", "qcar-controller", "controller", "qcar_grant_controller", "qcar_records_controller",
       "qcar_grants_controller"},
      {kActuator, "actuator", "qcar-actuator", "actuator", "qcar_grant_actuator", "qcar_records_actuator",
       "qcar_grants_actuator"},
      {kSensorLink, "sensor link", "qcar-link --link sensor", "link", "qcar_grant_sensor_link", "", ""},
      {kCommandLink, "command link", "qcar-link --link command", "link", "qcar_grant_command_link", "", ""},
  };
  return table;
}

// The lockstep's connections, one per producer: sensor (plant ->
// controller), command (controller -> actuator), applied (actuator ->
// plant); and beside it the road preview (plant -> controller, with
// controller.road = "preview").
const std::vector<Connection>& connections() {
  static const std::vector<Connection> table = {
      {"sensor", kPlant, "qcar_sensor", kController, SampleKind::kState, "sensor sample", &NetworkConfig::sensor,
       kSensorLink, "qcar_sensor_delivered"},
      {"command", kController, "qcar_force_command", kActuator, SampleKind::kForce, "command", &NetworkConfig::command,
       kCommandLink, "qcar_force_command_delivered"},
      {"applied", kActuator, "qcar_applied_force", kPlant, SampleKind::kForce, "applied force", nullptr, 0, ""},
      {"preview", kPlant, "qcar_road_preview", kController, SampleKind::kRoadPreview, "road preview", nullptr, 0, "",
       road_preview_steps},
  };
  return table;
}

// Step k: the plant outputs X(t_k); the controller computes U_k from the
// sensor sample the schedule names; the actuator outputs u_k from the
// command it names; the plant integrates t_k -> t_{k+1} with u_k held.
const std::vector<Stage>& stages() {
  static const std::vector<Stage> table = [] {
    const StageRow rows[] = {
        {kPlant, kPlantSample, nullptr, "sensor"},
        {kController, kControllerCommand, "sensor", "command"},
        {kActuator, kActuatorApply, "command", "applied"},
        {kPlant, kPlantAdvance, "applied", nullptr, true},
    };
    std::vector<Stage> resolved;
    for (const StageRow& r : rows)
      resolved.push_back({r.role, r.action, r.input != nullptr ? connection_index(r.input) : -1,
                          r.output != nullptr ? connection_index(r.output) : -1, r.between_rows});
    return resolved;
  }();
  return table;
}

const Role& role(std::int32_t number) {
  for (const Role& r : roles())
    if (r.number == number) return r;
  throw Error("no role " + std::to_string(number));
}

const Role& role_named(const std::string& name) {
  for (const Role& r : roles())
    if (name == r.name) return r;
  throw Error("no role named \"" + name + "\"");
}

int connection_index(const std::string& name) {
  const std::vector<Connection>& all = connections();
  for (std::size_t i = 0; i < all.size(); ++i)
    if (name == all[i].name) return static_cast<int>(i);
  throw Error("no connection named \"" + name + "\"");
}

const Stage* stage_of(std::int32_t role, std::int32_t action) {
  for (const Stage& s : stages())
    if (s.role == role && s.action == action) return &s;
  return nullptr;
}

std::int64_t block_phase_steps(const Scenario& s, std::int32_t role) {
  const std::int64_t sensor_delay = s.network.sensor.delay_ns / s.run.step_ns;
  if (role == kPlant) return 1;
  if (role == kController) return 1 + sensor_delay;
  return 0;
}

bool ends_block(const Scenario& s, std::int32_t role, std::int64_t step) {
  const std::int64_t block = s.run.block;
  const std::int64_t into = ((step + 1 - block_phase_steps(s, role)) % block + block) % block;
  return into == 0 || step >= s.run.steps();
}

int consumer_stage(int connection) {
  const std::vector<Stage>& all = stages();
  for (std::size_t i = 0; i < all.size(); ++i)
    if (all[i].input == connection) return static_cast<int>(i);
  return -1;
}

}  // namespace qcar::graph
