// The lockstep loop, written once for every transport. Step k, t_k = k h:
//   1. the plant outputs X(t_k)                           (plant_sample)
//   2. the sensor link delivers a sample X_j to the controller, which
//      computes U_k from it                                (controller_command)
//   3. the command link delivers a command U_i to the actuator, which
//      outputs u_k                                         (actuator_apply)
//   4. the plant integrates t_k -> t_{k+1}, u_k held        (plant_advance; not after the last row)
// Rows are k = 0..N, N = T/h. The network links (orchestrator/network_link.hpp)
// are the delivery schedule; without network settings they deliver j = k
// and i = k, so the loop adds no delay. A delivered sample is restamped
// with step k; `source_step` names the original (-1: zero, the equilibrium).
// A transport carries each exchange to the component that performs it, in
// this process or over DDS; it must not reorder, drop or delay them, so
// every transport gives the same numbers.
//
// The schedule does not depend on the data, so the loop announces it up to
// run.lookahead steps ahead (schedule()). A distributed transport sends
// it to the participants early; they then pass samples straight to each
// other and the orchestrator only collects, off the critical path.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>

#include "common/samples.hpp"
#include "common/scenario.hpp"
#include "orchestrator/network_link.hpp"

namespace qcar {

// source_step in real-time pacing: the receiver takes the newest sample that
// has arrived by its deadline and reports which one it took.
inline constexpr std::int64_t kNewestArrived = -2;

// What the receivers consume at one step: the stamps of the delivered
// samples (-1: zero; kNewestArrived in real-time pacing), and whether the
// plant advances after it (every step but the last row).
struct StepSchedule {
  std::int64_t step = 0;
  std::int64_t sensor_source = -1;
  std::int64_t command_source = -1;
  bool advance = false;
};

class LockstepTransport {
 public:
  virtual ~LockstepTransport() = default;
  // Step `schedule.step`, announced in step order before that step begins;
  // the run may still end before it.
  virtual void schedule(const StepSchedule&) {}
  virtual SensorSample plant_sample(std::int64_t step) = 0;
  virtual ForceSample controller_command(const SensorSample& delivered, std::int64_t source_step) = 0;
  virtual ForceSample actuator_apply(const ForceSample& delivered, std::int64_t source_step) = 0;
  virtual void plant_advance(const ForceSample& applied) = 0;
};

struct StepRecord {
  SensorSample sensor;
  ForceSample command;
  ForceSample applied;
};

struct EffectiveDelay {
  std::int64_t count = 0;  // steps where the applied force traces back to a sensor sample
  std::int64_t min_steps = 0, max_steps = 0;
  double sum_steps = 0;
  double mean_steps() const { return count > 0 ? sum_steps / static_cast<double>(count) : 0.0; }
};

struct LockstepOutcome {
  std::int64_t rows = 0;  // rows completed, k = 0..rows-1
  bool diverged = false;
  std::optional<TimeNs> diverged_at_ns;
  LinkStatistics sensor_link, command_link;
  // Age of the state behind u_k: k - (step of the sensor sample that produced
  // the command the actuator took d_a steps earlier), from the source steps
  // the receivers report they used.
  EffectiveDelay effective_delay;
};

// Runs rows 0..N. Stops early, cleanly, when |x1| or |x2| exceeds
// run.abort_above (that row is still recorded) or the state is not finite
// (it is not). Exceptions from the transport propagate; rows already
// passed to on_row stay delivered, and `outcome` (if given) holds the
// statistics so far.
LockstepOutcome run_lockstep(const Scenario& scenario, LockstepTransport& transport,
                             const std::function<void(const StepRecord&)>& on_row,
                             LockstepOutcome* outcome = nullptr);

}  // namespace qcar
