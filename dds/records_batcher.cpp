#include "dds/records_batcher.hpp"

namespace qcar::dds {

bool records_due(std::int64_t oldest_buffered, std::int64_t granted_through, std::int64_t lookahead_steps,
                 std::int64_t last_step) {
  return oldest_buffered + (lookahead_steps + 1) / 2 <= granted_through || granted_through >= last_step;
}

}  // namespace qcar::dds
