#include "dds/roles.hpp"

namespace qcar::dds {

const RoleInfo& role_info(std::int32_t role) { return graph::role(role); }

const char* role_name(std::int32_t role) {
  for (const graph::Role& r : graph::roles())
    if (r.number == role) return r.name;
  return "unknown";
}

}  // namespace qcar::dds
