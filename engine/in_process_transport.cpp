#include "engine/in_process_transport.hpp"

#include <string>

#include "common/errors.hpp"

namespace qcar {
namespace {

// Runs a component's call; its failure gets the role and step in front.
template <typename F>
auto as_role(const char* role, std::int64_t step, F&& f) {
  try {
    return f();
  } catch (const std::exception& e) {
    throw RunAborted(std::string("the ") + role + " reported an error at step " + std::to_string(step) + ": " +
                     e.what());
  }
}

}  // namespace

InProcessTransport::InProcessTransport(const Scenario& s) : step_ns_(s.run.step_ns) {
  for (const InProcessEntry& entry : in_process_components())
    components_.emplace_back(graph::role_named(entry.role).number, entry.make(s));
  for (const graph::Connection& c : graph::connections()) {
    const std::int64_t longest = c.model != nullptr ? (s.network.*c.model).max_delay_ns / s.run.step_ns : 0;
    kept_.push_back({StepWindow<StageSample>(longest), {}, {}});
    const std::int64_t horizon = c.ahead_steps != nullptr ? c.ahead_steps(s) : -1;
    if (horizon >= 0) ahead_.push_back({&player(c.producer), c.consumer, horizon});
  }
  for (const graph::Stage& stage : graph::stages()) {
    Performed p{&stage, &player(stage.role), graph::role(stage.role).name, graph::SampleKind::kState, {}};
    if (stage.input >= 0) p.input_kind = graph::connections()[static_cast<std::size_t>(stage.input)].kind;
    for (const Ahead& a : ahead_)
      if (a.consumer == stage.role) p.ahead.push_back(&a);
    stages_.push_back(std::move(p));
  }
}

InProcessComponent& InProcessTransport::player(std::int32_t role) const {
  for (const auto& [number, component] : components_)
    if (number == role) return *component;
  throw Error(std::string("no component plays the ") + graph::role(role).name +
              " in process (QCAR_COMPONENTS in CMakeLists.txt)");
}

const InProcessComponent& InProcessTransport::component(const std::string& role) const {
  return player(graph::role_named(role).number);
}

const StageSample& InProcessTransport::delivered(const Performed& p, std::int64_t stamp, std::int64_t step) {
  QCAR_DEMAND(stamp != kNewestArrived);  // real-time pacing runs over DDS only
  Kept& kept = kept_[static_cast<std::size_t>(p.stage->input)];
  const TimeNs time = step * step_ns_;
  if (p.input_kind == graph::SampleKind::kState) {
    if (stamp >= 0) {
      kept.delivered = kept.held.take(stamp, kept.window);  // measured at its step
    } else {
      SensorSample zero;  // the equilibrium, measured at no step
      zero.measured_step = -1;
      kept.delivered = zero;
    }
    SensorSample& x = std::get<SensorSample>(kept.delivered);
    x.step = step;
    x.time_ns = time;
    return kept.delivered;
  }
  const double force = stamp >= 0 ? std::get<ForceSample>(kept.held.take(stamp, kept.window)).force_N : 0.0;
  kept.delivered = ForceSample{step, time, force};
  return kept.delivered;
}

StageSample InProcessTransport::act(std::size_t index, const StepSchedule& schedule) {
  const Performed& p = stages_[index];
  const graph::Stage& stage = *p.stage;
  const std::int64_t k = schedule.step;
  const std::int64_t stamp = schedule.input_steps[index];
  static const StageSample kNoInput;
  const StageSample& input = stage.input >= 0 ? delivered(p, stamp, k) : kNoInput;
  // A consumer of samples ahead gets those through k + its horizon first.
  for (const Ahead* a : p.ahead)
    for (const RoadPreviewSample& r : a->producer->ahead_through(k + a->horizon_steps)) p.component->take_ahead(r);
  StageSample output = as_role(p.role, k, [&] { return p.component->act(stage.action, k, input); });
  if (ForceSample* f = std::get_if<ForceSample>(&output)) f->input_step = stage.input >= 0 ? stamp : -1;
  if (stage.output >= 0) kept_[static_cast<std::size_t>(stage.output)].window.push(k, output);
  return output;
}

}  // namespace qcar
