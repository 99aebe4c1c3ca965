// The receivers' count of what they dropped as untrusted: the participants
// of a run and the orchestrator check every sample against it before use.
#pragma once

#include <cstdint>

namespace qcar {

// Input samples a receiver dropped as untrusted (docs/protocol.md, "Untrusted samples").
struct RejectedSamples {
  std::int64_t wrong_run = 0;   // another run's id
  std::int64_t duplicate = 0;   // a step already received
  std::int64_t stale = 0;       // a step too old to be used
  std::int64_t unexpected = 0;  // a step the protocol cannot have produced yet
  // Whether a received sample may be used; if not, counts why. Its step
  // must lie in [oldest_usable, newest_possible].
  bool admit(bool same_run, bool already_have, std::int64_t step, std::int64_t oldest_usable,
             std::int64_t newest_possible) {
    if (!same_run) return ++wrong_run, false;
    if (already_have) return ++duplicate, false;
    if (step < oldest_usable) return ++stale, false;
    if (step > newest_possible) return ++unexpected, false;
    return true;
  }
};

}  // namespace qcar
