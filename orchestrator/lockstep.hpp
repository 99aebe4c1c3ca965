// The lockstep loop, written once for every transport. Step k, t_k = k h:
//   1. the plant outputs X(t_k)                  (plant_sample)
//   2. the controller computes U_k from it        (controller_command)
//   3. the actuator outputs u_k = U_{k-d}         (actuator_apply)
//   4. the plant integrates t_k -> t_{k+1}, u_k held (plant_advance; not after the last row)
// Rows are k = 0..N, N = T/h. A transport carries each exchange to the
// component that performs it, in this process or over DDS; it must not
// reorder, drop or delay them, so every transport gives the same numbers.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>

#include "common/samples.hpp"
#include "common/scenario.hpp"

namespace qcar {

class LockstepTransport {
 public:
  virtual ~LockstepTransport() = default;
  virtual SensorSample plant_sample(std::int64_t step) = 0;
  virtual ForceSample controller_command(const SensorSample& sensor) = 0;
  virtual ForceSample actuator_apply(const ForceSample& command) = 0;
  virtual void plant_advance(const ForceSample& applied) = 0;
};

struct StepRecord {
  SensorSample sensor;
  ForceSample command;
  ForceSample applied;
};

struct LockstepOutcome {
  std::int64_t rows = 0;  // rows completed, k = 0..rows-1
  bool diverged = false;
  std::optional<TimeNs> diverged_at_ns;
};

// Runs rows 0..N. Stops early, cleanly, when |x1| or |x2| exceeds
// run.abort_above (that row is still recorded) or the state is not finite
// (it is not). Exceptions from the transport propagate; rows already
// passed to on_row stay delivered.
LockstepOutcome run_lockstep(const RunConfig& run, LockstepTransport& transport,
                             const std::function<void(const StepRecord&)>& on_row);

}  // namespace qcar
