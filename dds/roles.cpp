#include "dds/roles.hpp"

#include "qcar.h"

namespace qcar::dds {

// The graph's numbers of the existing roles and actions are the IDL's.
static_assert(graph::kOrchestrator == qcar_ROLE_ORCHESTRATOR && graph::kPlant == qcar_ROLE_PLANT &&
              graph::kController == qcar_ROLE_CONTROLLER && graph::kActuator == qcar_ROLE_ACTUATOR &&
              graph::kSensorLink == qcar_ROLE_SENSOR_LINK && graph::kCommandLink == qcar_ROLE_COMMAND_LINK);
static_assert(graph::kPlantSample == qcar_ACTION_PLANT_SAMPLE &&
              graph::kControllerCommand == qcar_ACTION_CONTROLLER_COMMAND &&
              graph::kActuatorApply == qcar_ACTION_ACTUATOR_APPLY && graph::kPlantAdvance == qcar_ACTION_PLANT_ADVANCE);

const RoleInfo& role_info(std::int32_t role) { return graph::role(role); }

const char* role_name(std::int32_t role) {
  for (const graph::Role& r : graph::roles())
    if (r.number == role) return r.name;
  return "unknown";
}

}  // namespace qcar::dds
