// The run's graph in one DDS-free table (docs/architecture.md, "A
// component"): the roles, the connections between them, and the stages of
// one lockstep step. The lockstep loop, both transports, the participants'
// ports, the relays and the launcher all read it; a new component is its
// folder, its rows here, and its name in the top CMakeLists.txt's
// QCAR_COMPONENTS. Role and action numbers are the wire's (idl/qcar.idl
// names the existing ones for outside participants; a unit test keeps the
// two equal).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/scenario.hpp"

namespace qcar::graph {

// The wire's numbers of the existing roles (idl/qcar.idl's ROLE_*) and of
// their actions (ACTION_*), for the DDS-free libraries that act on them.
inline constexpr std::int32_t kOrchestrator = 0, kPlant = 1, kController = 2, kActuator = 3, kSensorLink = 4,
                              kCommandLink = 5;
inline constexpr std::int32_t kPlantSample = 1, kControllerCommand = 2, kActuatorApply = 3, kPlantAdvance = 4;

// What a connection carries: a state (SensorSample), a force (ForceSample),
// or the road ahead (RoadPreviewSample).
enum class SampleKind { kState, kForce, kRoadPreview };

struct Role {
  std::int32_t number;      // on the wire: qcar_ROLE_* for the existing ones
  const char* name;         // in messages and logs: "plant", "sensor link"
  const char* program;      // the command line that plays it: "qcar-plant"
  const char* identity;     // its DDS Security identity (deploy/security/make-pki.sh)
  const char* grant_topic;  // where its step grants arrive (empty: it takes none)
  // Where it sends its outputs to the orchestrator in batches (empty: it
  // records none that way; docs/protocol.md, "Records in batches").
  const char* records_topic;
  // Where its grants arrive in blocks, StepGrants (empty: one by one only;
  // docs/protocol.md, "Blocks").
  const char* grant_blocks_topic;
};

struct Connection {
  const char* name;       // the link's name: network.<name>.*, qcar-link --link <name>
  std::int32_t producer;  // a Role::number
  const char* topic;
  std::int32_t consumer;
  SampleKind kind;
  const char* sample;  // what it carries, in messages: "sensor sample"
  // The scenario's model of the link (network.<name>.*); nullptr: ideal.
  NetworkLinkConfig NetworkConfig::*model;
  std::int32_t relay;           // the qcar-link relay that can carry it; 0: none
  const char* delivered_topic;  // what the relay republishes, for the consumer to read instead
  // A connection beside the lockstep, whose samples run ahead of it: acting
  // on step k needs them through k + ahead_steps(scenario); -1: the
  // scenario does not use it. nullptr: a lockstep connection, whose sample
  // a grant names.
  std::int64_t (*ahead_steps)(const Scenario&) = nullptr;
};

// One action of a step, in the loop's order. A stage consumes the sample of
// its input connection that the delivery schedule names and produces the
// step's sample on its output connection. Stage 0 opens a row (it has no
// input); stages `between_rows` run after the row is complete, and only when
// another row follows (the plant's advance).
struct Stage {
  std::int32_t role;
  std::int32_t action;  // on the wire: qcar_ACTION_* for the existing ones
  int input = -1;       // index into connections(); -1: none
  int output = -1;      // index into connections(); -1: none
  bool between_rows = false;
};

const std::vector<Role>& roles();
const std::vector<Connection>& connections();
const std::vector<Stage>& stages();

// Error for a role or connection that is not in the table.
const Role& role(std::int32_t number);
const Role& role_named(const std::string& name);
int connection_index(const std::string& name);
// The stage at which `role` performs `action`; nullptr for none.
const Stage* stage_of(std::int32_t role, std::int32_t action);
// The stage that consumes connection `connection`, or -1 for none.
int consumer_stage(int connection);

// Blocks (docs/protocol.md, "Blocks"): where `role`'s blocks of
// s.run.block steps start, as a step modulo the block. Around the loop
// each role's outputs run ahead of its input by its own shift: the plant's
// state k + 1 needs the force k, the controller's command k the sensor
// sample k - delta_s, the actuator's force k the command k - L - delta_c.
// With the actuator at 0, the plant at 1 and the controller at
// 1 + delta_s, blocks of the loop's span (loop_span_steps()) are whole for
// every role, each made from its producer's whole blocks; for any other
// block the run is the same, only slower. 0 for every other role.
std::int64_t block_phase_steps(const Scenario& s, std::int32_t role);
// Whether `step` is the last of its block for `role`, or the run's last step.
bool ends_block(const Scenario& s, std::int32_t role, std::int64_t step);

// The connections every run has, by index: the quarter car's row is the
// plant's state, the controller's command and the actuator's applied force.
// (Variables, not calls: the loop's observers read them at every row.)
inline const int kSensorConnection = connection_index("sensor");
inline const int kCommandConnection = connection_index("command");
inline const int kAppliedConnection = connection_index("applied");

}  // namespace qcar::graph
