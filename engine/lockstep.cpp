#include "engine/lockstep.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>

#include "common/errors.hpp"

namespace qcar {
namespace {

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
  throw RunAborted(text);
}

// on_row for each row.
class RowFunction final : public LockstepObserver {
 public:
  explicit RowFunction(const std::function<void(const StepRecord&)>& f) : f_(f) {}
  void on_row(const StepRecord& row, std::int64_t) override { f_(row); }

 private:
  const std::function<void(const StepRecord&)>& f_;
};

}  // namespace

EffectiveDelayObserver::EffectiveDelayObserver(const Scenario& scenario, EffectiveDelay& into)
    : actuator_steps_(scenario.actuator.delay_ns / scenario.run.step_ns),
      delay_(into),
      command_input_steps_(actuator_steps_ + scenario.network.command.max_delay_ns / scenario.run.step_ns),
      applied_input_steps_(actuator_steps_) {}

void EffectiveDelayObserver::on_row(const StepRecord& row, std::int64_t) {
  const std::int64_t k = row.sensor().step;
  last_age_steps_ = -1;
  command_input_steps_.push(k, row.command().input_step);
  applied_input_steps_.push(k, row.applied().input_step);
  // u_k is the command the actuator took d_a steps ago.
  const std::int64_t* taken = applied_input_steps_.find(k - actuator_steps_);
  if (taken == nullptr || *taken < 0) return;
  const std::int64_t* origin = command_input_steps_.find(*taken);
  if (origin == nullptr || *origin < 0) return;
  const std::int64_t age = k - *origin;
  last_age_steps_ = age;
  delay_.min_steps = delay_.count == 0 ? age : std::min(delay_.min_steps, age);
  delay_.max_steps = delay_.count == 0 ? age : std::max(delay_.max_steps, age);
  delay_.sum_steps += static_cast<double>(age);
  ++delay_.count;
}

LockstepOutcome run_lockstep(const Scenario& scenario, LockstepTransport& transport,
                             const std::vector<LockstepObserver*>& observers, LockstepOutcome* progress) {
  LockstepOutcome local;
  LockstepOutcome& outcome = progress != nullptr ? *progress : local;
  const EffectiveDelay effective = outcome.effective_delay;  // an observer's, filled as it goes
  outcome = {};
  outcome.effective_delay = effective;
  const RunConfig& run = scenario.run;
  const std::vector<graph::Stage>& stages = graph::stages();
  const std::vector<graph::Connection>& connections = graph::connections();
  QCAR_DEMAND(stages.size() <= kMaxStages && connections.size() <= kMaxConnections);
  // Each modelled connection's link in virtual time (an ideal one delivers j = k).
  std::vector<std::optional<NetworkLink>> links(connections.size());
  for (std::size_t c = 0; c < connections.size(); ++c)
    if (connections[c].model != nullptr) links[c].emplace(scenario.network.*connections[c].model, run.step_ns);
  // The scenario's two links' statistics, for the outcome.
  const auto link_modelled_by = [&](NetworkLinkConfig NetworkConfig::*model) -> const NetworkLink* {
    for (std::size_t c = 0; c < connections.size(); ++c)
      if (connections[c].model == model && links[c]) return &*links[c];
    return nullptr;
  };
  const NetworkLink* sensor_link = link_modelled_by(&NetworkConfig::sensor);
  const NetworkLink* command_link = link_modelled_by(&NetworkConfig::command);
  const auto statistics_of = [](const NetworkLink* link) {
    return link != nullptr ? link->statistics() : LinkStatistics{};
  };
  std::vector<const char*> role_names;  // for a force's error
  for (const graph::Stage& stage : stages) role_names.push_back(graph::role(stage.role).name);

  const std::int64_t last = run.steps();
  StepRecord row;  // each row overwrites every stage's output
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
      StepSchedule sched(j);
      sched.advance = j < last;
      for (std::size_t i = 0; i < stages.size(); ++i) {
        const int input = stages[i].input;
        if (input < 0) continue;
        std::optional<NetworkLink>& link = links[static_cast<std::size_t>(input)];
        if (run.pacing == Pacing::kRealtime) {
          sched.input_steps[i] = kNewestArrived;  // the receivers take what has arrived on the wall clock
        } else if (link) {
          link->send(j);
          sched.input_steps[i] = link->receive(j).stamp.value_or(-1);
        } else {
          sched.input_steps[i] = j;
        }
      }
      planned.push_back({sched, statistics_of(sensor_link), statistics_of(command_link)});
      transport.schedule(sched);
    }
  };

  for (std::int64_t k = 0; k <= last; ++k) {
    plan_through(k + run.lookahead_steps);
    const Planned& plan = planned.front();  // popped once the step is run
    bool not_finite = false;
    for (std::size_t i = 0; i < stages.size() && !not_finite; ++i) {
      if (stages[i].between_rows) continue;
      StageSample out = transport.act(i, plan.schedule);
      if (stages[i].output < 0) continue;
      if (const SensorSample* x = std::get_if<SensorSample>(&out)) not_finite = !finite(*x);
      if (const ForceSample* f = std::get_if<ForceSample>(&out)) require_finite_force(role_names[i], k, f->force_N);
      if (!not_finite) row.outputs[static_cast<std::size_t>(stages[i].output)] = std::move(out);
    }
    const SensorSample& state = row.sensor();
    if (not_finite) {
      outcome.diverged = true;
      outcome.diverged_at_ns = k * run.step_ns;
      break;
    }
    for (LockstepObserver* observer : observers) observer->on_row(row, k + 1);
    outcome.rows = k + 1;
    outcome.sensor_link = plan.sensor_link;
    outcome.command_link = plan.command_link;
    if (std::abs(state.state[0]) > run.abort_above_m || std::abs(state.state[1]) > run.abort_above_m) {
      outcome.diverged = true;
      outcome.diverged_at_ns = state.time_ns;
      break;
    }
    if (k < last)
      for (std::size_t i = 0; i < stages.size(); ++i)
        if (stages[i].between_rows) transport.act(i, plan.schedule);
    planned.pop_front();
  }
  return outcome;
}

LockstepOutcome run_lockstep(const Scenario& scenario, LockstepTransport& transport,
                             const std::function<void(const StepRecord&)>& on_row, LockstepOutcome* progress) {
  LockstepOutcome local;
  LockstepOutcome& outcome = progress != nullptr ? *progress : local;
  outcome.effective_delay = {};
  EffectiveDelayObserver effective(scenario, outcome.effective_delay);
  RowFunction rows(on_row);
  return run_lockstep(scenario, transport, {&effective, &rows}, &outcome);
}

}  // namespace qcar
