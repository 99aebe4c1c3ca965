#include "orchestrator/lockstep.hpp"

#include <cmath>

namespace qcar {

LockstepOutcome run_lockstep(const RunConfig& run, LockstepTransport& transport,
                             const std::function<void(const StepRecord&)>& on_row) {
  LockstepOutcome outcome;
  const std::int64_t last = run.steps();
  for (std::int64_t k = 0; k <= last; ++k) {
    StepRecord row;
    row.sensor = transport.plant_sample(k);
    bool finite = std::isfinite(row.sensor.road_height_m) && std::isfinite(row.sensor.road_vertical_speed);
    for (double v : row.sensor.state) finite = finite && std::isfinite(v);
    if (!finite) {
      outcome.diverged = true;
      outcome.diverged_at_ns = row.sensor.time_ns;
      return outcome;
    }
    row.command = transport.controller_command(row.sensor);
    row.applied = transport.actuator_apply(row.command);
    on_row(row);
    outcome.rows = k + 1;
    if (std::abs(row.sensor.state[0]) > run.abort_above_m || std::abs(row.sensor.state[1]) > run.abort_above_m) {
      outcome.diverged = true;
      outcome.diverged_at_ns = row.sensor.time_ns;
      return outcome;
    }
    if (k < last) transport.plant_advance(row.applied);
  }
  return outcome;
}

}  // namespace qcar
