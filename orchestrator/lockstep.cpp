#include "orchestrator/lockstep.hpp"

#include <cstdio>
#include <stdexcept>

#include <algorithm>
#include <cmath>
#include <deque>

#include "common/errors.hpp"

namespace qcar {
namespace {

// Values by step over a sliding window of the most recent steps.
template <typename T>
class StepWindow {
 public:
  explicit StepWindow(std::int64_t length) : length_(length + 1) {}
  void push(std::int64_t step, const T& value) {
    if (values_.empty()) first_ = step;
    values_.push_back(value);
    while (static_cast<std::int64_t>(values_.size()) > length_) {
      values_.pop_front();
      ++first_;
    }
  }
  const T* find(std::int64_t step) const {
    if (values_.empty() || step < first_ || step >= first_ + static_cast<std::int64_t>(values_.size())) return nullptr;
    return &values_[static_cast<std::size_t>(step - first_)];
  }

 private:
  std::int64_t length_;
  std::int64_t first_ = 0;
  std::deque<T> values_;
};

template <typename T>
class HeldSample {
 public:
  const T& take(std::int64_t stamp, const StepWindow<T>& window) {
    if (stamp != stamp_) {
      const T* found = window.find(stamp);
      QCAR_DEMAND(found != nullptr);  // a fresh delivery is never older than max_delay
      stamp_ = stamp;
      value_ = *found;
    }
    return value_;
  }

 private:
  std::int64_t stamp_ = -1;
  T value_{};
};

bool finite(const SensorSample& s) {
  bool ok = std::isfinite(s.road_height_m) && std::isfinite(s.road_vertical_speed);
  for (double v : s.state) ok = ok && std::isfinite(v);
  return ok;
}

// A component's output that is not a number ends the run, in words that
// match what a participant reports over DDS ("the controller reported an
// error at step 252: its output for step 252 has a non-finite value:
// force_n = -inf"), so that qcar simulate and qcar run stop alike and no
// NaN is ever recorded.
void require_finite_force(const char* role, std::int64_t step, double force) {
  if (std::isfinite(force)) return;
  char text[200];
  std::snprintf(text, sizeof text,
                "the %s reported an error at step %lld: its output for step %lld has a non-finite value: force_n = %g",
                role, static_cast<long long>(step), static_cast<long long>(step), force);
  throw std::runtime_error(text);
}

}  // namespace

LockstepOutcome run_lockstep(const Scenario& scenario, LockstepTransport& transport,
                             const std::function<void(const StepRecord&)>& on_row, LockstepOutcome* progress) {
  LockstepOutcome local;
  LockstepOutcome& outcome = progress != nullptr ? *progress : local;
  outcome = {};
  const RunConfig& run = scenario.run;
  NetworkLink sensor_link(scenario.network.sensor, run.step_ns);
  NetworkLink command_link(scenario.network.command, run.step_ns);
  const std::int64_t actuator_steps = scenario.actuator.delay_ns / run.step_ns;
  const bool realtime = run.realtime;
  StepWindow<SensorSample> sensors(sensor_link.max_delay_steps());
  StepWindow<ForceSample> commands(command_link.max_delay_steps());
  // For the effective delay: which sensor step each command came from, and
  // which command step the actuator took at each step.
  StepWindow<std::int64_t> command_source(actuator_steps + command_link.max_delay_steps());
  StepWindow<std::int64_t> actuator_source(actuator_steps);
  // A held sample may be older than the window; keep the one in use.
  HeldSample<SensorSample> held_sensor;
  HeldSample<ForceSample> held_command;
  auto& effective = outcome.effective_delay;

  const std::int64_t last = run.steps();
  // The schedule of the steps announced but not yet run, with the link
  // statistics as they stand once that step is run.
  struct Planned {
    StepSchedule schedule;
    LinkStatistics sensor_link, command_link;
  };
  std::deque<Planned> planned;
  std::int64_t next_to_plan = 0;
  const auto plan_through = [&](std::int64_t through) {
    for (; next_to_plan <= std::min(through, last); ++next_to_plan) {
      const std::int64_t j = next_to_plan;
      StepSchedule sched{j, kNewestArrived, kNewestArrived, j < last};
      if (!realtime) {
        sensor_link.send(j);
        sched.sensor_source = sensor_link.receive(j).stamp.value_or(-1);
        command_link.send(j);
        sched.command_source = command_link.receive(j).stamp.value_or(-1);
      }
      planned.push_back({sched, sensor_link.statistics(), command_link.statistics()});
      transport.schedule(sched);
    }
  };

  for (std::int64_t k = 0; k <= last; ++k) {
    plan_through(k + run.lookahead_steps);
    const Planned plan = planned.front();
    planned.pop_front();
    const TimeNs t = k * run.step_ns;
    StepRecord row;
    row.sensor = transport.plant_sample(k);
    if (!finite(row.sensor)) {
      outcome.diverged = true;
      outcome.diverged_at_ns = row.sensor.time_ns;
      break;
    }
    // Real-time pacing: the receivers take what has arrived on the wall clock.
    SensorSample delivered_sensor;  // zero: the equilibrium
    const std::int64_t sensor_source = plan.schedule.sensor_source;
    if (!realtime) {
      sensors.push(k, row.sensor);
      if (sensor_source >= 0) delivered_sensor = held_sensor.take(sensor_source, sensors);
    }
    delivered_sensor.step = k;
    delivered_sensor.time_ns = t;
    row.command = transport.controller_command(delivered_sensor, sensor_source);
    require_finite_force("controller", k, row.command.force_N);

    command_source.push(k, row.command.source_step);
    ForceSample delivered_command{k, t, 0.0};
    const std::int64_t command_source_step = plan.schedule.command_source;
    if (!realtime) {
      commands.push(k, row.command);
      if (command_source_step >= 0) delivered_command.force_N = held_command.take(command_source_step, commands).force_N;
    }
    row.applied = transport.actuator_apply(delivered_command, command_source_step);
    require_finite_force("actuator", k, row.applied.force_N);
    actuator_source.push(k, row.applied.source_step);

    // u_k is the command the actuator took d_a steps ago.
    if (const std::int64_t* taken = actuator_source.find(k - actuator_steps); taken && *taken >= 0) {
      if (const std::int64_t* origin = command_source.find(*taken); origin && *origin >= 0) {
        const std::int64_t age = k - *origin;
        effective.min_steps = effective.count == 0 ? age : std::min(effective.min_steps, age);
        effective.max_steps = effective.count == 0 ? age : std::max(effective.max_steps, age);
        effective.sum_steps += static_cast<double>(age);
        ++effective.count;
      }
    }

    on_row(row);
    outcome.rows = k + 1;
    outcome.sensor_link = plan.sensor_link;
    outcome.command_link = plan.command_link;
    if (std::abs(row.sensor.state[0]) > run.abort_above_m || std::abs(row.sensor.state[1]) > run.abort_above_m) {
      outcome.diverged = true;
      outcome.diverged_at_ns = row.sensor.time_ns;
      break;
    }
    if (k < last) transport.plant_advance(row.applied);
  }
  return outcome;
}

}  // namespace qcar
