// The roles of a run and the topics they exchange (docs/protocol.md).
// Adding a role: its ROLE_ constant in idl/qcar.idl (const long), one row in
// kRoles (roles.cpp), its connections' rows (dds/connections.cpp), and a
// binding served by dds/component_node.hpp (or dds/relay_node.hpp); a
// component in the lockstep also needs its step in the loop and both
// transports (docs/architecture.md, "Where a change goes").
#pragma once

#include <cstdint>
#include <string>

namespace qcar::dds {

struct RoleInfo {
  std::int32_t role;        // qcar_ROLE_*
  const char* name;         // in messages and logs: "plant", "sensor link"
  const char* program;      // the command line that plays it: "qcar-plant"
  const char* identity;     // its DDS Security identity (deploy/security/make-pki.sh)
  const char* grant_topic;  // where its step grants arrive (empty: it takes none)
  // Where it sends its outputs to the orchestrator in batches (empty: it
  // records none that way; docs/protocol.md, "Records in batches").
  const char* records_topic;
};

// The row of `role`; Error for a role that is not in the table.
const RoleInfo& role_info(std::int32_t role);

// role_info(role).name, or "unknown" (for messages about what came from the network).
const char* role_name(std::int32_t role);

// Topic names; the type names are what idlc gives them (qcar::RunConfig, ...).
// Each role has a grant topic of its own, so that a grant wakes only the
// process it is for (RoleInfo::grant_topic).
inline constexpr const char* kRunConfigTopic = "qcar_run_config";
inline constexpr const char* kSensorTopic = "qcar_sensor";
inline constexpr const char* kForceCommandTopic = "qcar_force_command";
inline constexpr const char* kAppliedForceTopic = "qcar_applied_force";
// What the qcar-link relays republish, for the receiving role to read instead.
inline constexpr const char* kSensorDeliveredTopic = "qcar_sensor_delivered";
inline constexpr const char* kForceCommandDeliveredTopic = "qcar_force_command_delivered";
inline constexpr const char* kRoadPreviewTopic = "qcar_road_preview";
inline constexpr const char* kStatusTopic = "qcar_status";
inline constexpr const char* kProgressTopic = "qcar_progress";

// The input_step of an ACTION_END that ends a run the orchestrator aborted
// (a normal END carries -1): leave at once, the grants before it will not
// be served (docs/protocol.md, "Participant life cycle", step 5).
inline constexpr std::int64_t kAbortedRunInputStep = -2;

}  // namespace qcar::dds
