// The roles of a run and the topics beside the graph (docs/protocol.md).
// The roles themselves are rows of the run's graph (common/run_graph.cpp);
// adding one is its rows there (docs/architecture.md, "A component").
#pragma once

#include <cstdint>
#include <string>

#include "common/run_graph.hpp"

namespace qcar::dds {

using RoleInfo = graph::Role;

// The row of `role`; Error for a role that is not in the table.
const RoleInfo& role_info(std::int32_t role);

// role_info(role).name, or "unknown" (for messages about what came from the network).
const char* role_name(std::int32_t role);

// Topic names beside the graph's connections; the type names are what idlc
// gives them (qcar::RunConfig, ...). Each role has a grant topic of its own,
// so that a grant wakes only the process it is for (Role::grant_topic).
inline constexpr const char* kRunConfigTopic = "qcar_run_config";
inline constexpr const char* kStatusTopic = "qcar_status";
inline constexpr const char* kProgressTopic = "qcar_progress";
inline constexpr const char* kLiveTopic = "qcar_live";  // the live view (qcar watch --serve)

// The input_step of an ACTION_END that ends a run the orchestrator aborted
// (a normal END carries -1): leave at once, the grants before it will not
// be served (docs/protocol.md, "Participant life cycle", step 5).
inline constexpr std::int64_t kAbortedRunInputStep = -2;

}  // namespace qcar::dds
