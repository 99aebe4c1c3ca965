#include "dds/roles.hpp"

#include "common/errors.hpp"
#include "qcar.h"

namespace qcar::dds {
namespace {

constexpr RoleInfo kRoles[] = {
    {qcar_ROLE_ORCHESTRATOR, "orchestrator", "qcar run", "orchestrator", "", ""},
    {qcar_ROLE_PLANT, "plant", "qcar-plant", "plant", "qcar_grant_plant", "qcar_records_plant"},
    {qcar_ROLE_CONTROLLER, "controller", "qcar-controller", "controller", "qcar_grant_controller", "qcar_records_controller"},
    {qcar_ROLE_ACTUATOR, "actuator", "qcar-actuator", "actuator", "qcar_grant_actuator", "qcar_records_actuator"},
    {qcar_ROLE_SENSOR_LINK, "sensor link", "qcar-link --link sensor", "link", "qcar_grant_sensor_link", ""},
    {qcar_ROLE_COMMAND_LINK, "command link", "qcar-link --link command", "link", "qcar_grant_command_link", ""},
};

const RoleInfo* find(std::int32_t role) {
  for (const RoleInfo& r : kRoles)
    if (r.role == role) return &r;
  return nullptr;
}

}  // namespace

const RoleInfo& role_info(std::int32_t role) {
  if (const RoleInfo* r = find(role)) return *r;
  throw Error("no role " + std::to_string(role));
}

const char* role_name(std::int32_t role) {
  const RoleInfo* r = find(role);
  return r != nullptr ? r->name : "unknown";
}

}  // namespace qcar::dds
