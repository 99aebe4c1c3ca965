// The caller's callbacks as the generic node's bindings (dds/binding.hpp),
// one per role: the node does the protocol, a binding only converts
// between the wire types and the header's plain structs.
#include <csignal>
#include <cstring>
#include <memory>
#include <optional>
#include <vector>

#include "common/errors.hpp"
#include "dds/component_node.hpp"
#include "participant/handle.hpp"

namespace qcar::participant_library {

thread_local bool t_in_callback = false;

namespace {

using qcar::dds::Delivered;

// Calls one C callback. Its words are its own (set_error(), or a getter it
// called that failed), never those of an earlier callback that recovered.
template <typename Callback>
void call(qcar_participant* p, const char* name, Callback&& callback) {
  p->callback_error.clear();
  if (const int r = callback(); r != 0) throw_callback_error(p, name, r);
}

void call_prepare(qcar_participant* p, const qcar::Scenario& scenario) {
  const InCallback in_callback;
  p->config.owner = p;
  p->config.scenario = &scenario;
  p->config.toml.clear();
  p->counts.clear();
  if (p->prepare != nullptr) call(p, "prepare", [&] { return p->prepare(p->prepare_user, &p->config); });
  if (p->role == QCAR_ROLE_PLANT && (p->sample == nullptr || p->advance == nullptr))
    throw qcar::Error("no plant callbacks: qcar_participant_on_plant() before the run");
  if (p->role == QCAR_ROLE_CONTROLLER && p->state_step == nullptr)
    throw qcar::Error("no step callback: qcar_participant_on_state() before the run");
  if (p->role == QCAR_ROLE_ACTUATOR && p->force_step == nullptr && p->consume == nullptr)
    throw qcar::Error("no step callback: qcar_participant_on_force(), or _pipeline_force() in prepare");
  const bool previewed = qcar::road_preview_steps(scenario) >= 0;
  if (previewed && p->role == QCAR_ROLE_PLANT && p->road_ahead == nullptr)
    throw qcar::InputError(
        "the run previews the road (controller.road = \"preview\"), and this plant gives none "
        "(qcar_participant_on_road_ahead)");
  if (previewed && p->role == QCAR_ROLE_CONTROLLER && p->road_preview == nullptr)
    throw qcar::InputError(
        "the run previews the road (controller.road = \"preview\"), and this controller takes none "
        "(qcar_participant_on_road_preview)");
}

qcar_road road_of(const qcar::RoadPreviewSample& s) {
  return {s.step, s.time_ns, s.road_height_m, s.road_vertical_speed};
}

qcar_grant grant_of(const qcar_StepGrant& g) { return {g.grant_step, g.sim_time_ns}; }

template <typename InputWire>
qcar_ForceSample force_wire(const qcar_StepGrant& g, const qcar_force& out, const Delivered<InputWire>& in) {
  return qcar::dds::force_output(qcar::ForceSample{g.grant_step, g.sim_time_ns, out.force_n, in.step}, in);
}

class PlantCallbacks final : public qcar::dds::Binding<qcar_ForceSample, qcar_SensorSample> {
 public:
  explicit PlantCallbacks(qcar_participant* p) : p_(p) {}
  std::int32_t role() const override { return qcar_ROLE_PLANT; }
  void prepare(const qcar::Scenario& scenario) override { call_prepare(p_, scenario); }
  // X_k depends on the applied forces through u_{k-1}: no direct feedthrough.
  std::int64_t lead_steps() const override { return 1; }
  // SAMPLE k, ADVANCE k, SAMPLE k + 1, ...: both name the step the state is at.
  std::int64_t next_grant_step(std::int64_t) const override { return state_step_; }
  std::vector<qcar::RoadPreviewSample> previews_for(const qcar_StepGrant& g, std::int64_t through) override {
    const InCallback in_callback;
    std::vector<qcar::RoadPreviewSample> out;
    if (g.action != qcar_ACTION_PLANT_SAMPLE || p_->road_ahead == nullptr) return out;
    for (; previewed_through_ < through; ++previewed_through_) {
      qcar_road road{previewed_through_ + 1, 0, 0.0, 0.0};
      call(p_, "road ahead", [&] { return p_->road_ahead(p_->road_ahead_user, road.step, &road); });
      out.push_back({road.step, road.time_ns, road.height, road.vertical_speed});
    }
    return out;
  }

  std::optional<qcar_SensorSample> act(const qcar_StepGrant& g, const Delivered<qcar_ForceSample>& in) override {
    const InCallback in_callback;
    const qcar_grant grant = grant_of(g);
    if (g.action == qcar_ACTION_PLANT_ADVANCE) {
      const qcar_force applied{in.step, in.sample.sim_time_ns, in.sample.force_n};
      call(p_, "advance", [&] { return p_->advance(p_->plant_user, &grant, &applied); });
      state_step_ = g.grant_step + 1;
      // Reported with the next sample: the input its state last consumed.
      last_input_step_ = in.step;
      last_input_latency_ns_ = in.latency_ns;
      return std::nullopt;
    }
    qcar_state state{g.grant_step, g.sim_time_ns, {}, 0.0, 0.0};
    call(p_, "sample", [&] { return p_->sample(p_->plant_user, &grant, &state); });
    qcar_SensorSample out{};
    out.sample_step = g.grant_step;
    out.sim_time_ns = g.sim_time_ns;
    std::memcpy(out.state, state.x, sizeof out.state);
    out.road_height = state.road_height;
    out.road_vertical_speed = state.road_vertical_speed;
    out.input_step = last_input_step_;
    out.input_latency_ns = last_input_latency_ns_;
    return out;
  }
  qcar::dds::ExitCounts exit_counts() const override { return p_->counts; }

 private:
  qcar_participant* p_;
  std::int64_t state_step_ = 0;
  std::int64_t previewed_through_ = -1;
  std::int64_t last_input_step_ = -1;
  std::int64_t last_input_latency_ns_ = -1;
};

class ControllerCallbacks final : public qcar::dds::Binding<qcar_SensorSample, qcar_ForceSample> {
 public:
  explicit ControllerCallbacks(qcar_participant* p) : p_(p) {}
  std::int32_t role() const override { return qcar_ROLE_CONTROLLER; }
  void prepare(const qcar::Scenario& scenario) override { call_prepare(p_, scenario); }
  void on_preview(const qcar::RoadPreviewSample& s) override {
    const InCallback in_callback;
    const qcar_road road = road_of(s);
    call(p_, "road preview", [&] { return p_->road_preview(p_->road_preview_user, &road); });
  }
  qcar::dds::ExitCounts exit_counts() const override { return p_->counts; }

  std::optional<qcar_ForceSample> act(const qcar_StepGrant& g, const Delivered<qcar_SensorSample>& in) override {
    const InCallback in_callback;
    qcar_state state{in.step, in.sample.sim_time_ns, {}, in.sample.road_height, in.sample.road_vertical_speed};
    std::memcpy(state.x, in.sample.state, sizeof state.x);
    const qcar_grant grant = grant_of(g);
    qcar_force out{g.grant_step, g.sim_time_ns, 0.0};
    call(p_, "step", [&] { return p_->state_step(p_->step_user, &grant, &state, &out); });
    return force_wire(g, out, in);
  }

 private:
  qcar_participant* p_;
};

class ActuatorCallbacks final : public qcar::dds::Binding<qcar_ForceSample, qcar_ForceSample> {
 public:
  explicit ActuatorCallbacks(qcar_participant* p) : p_(p) {}
  std::int32_t role() const override { return qcar_ROLE_ACTUATOR; }
  void prepare(const qcar::Scenario& scenario) override { call_prepare(p_, scenario); }
  std::int64_t lead_steps() const override { return p_->consume != nullptr ? p_->lead_steps : 0; }
  bool pipelines() const override { return lead_steps() > 0; }
  qcar::dds::ExitCounts exit_counts() const override { return p_->counts; }

  std::optional<qcar_ForceSample> act(const qcar_StepGrant& g, const Delivered<qcar_ForceSample>& in) override {
    const InCallback in_callback;
    const qcar_grant grant = grant_of(g);
    const qcar_force command = command_of(in);
    qcar_force out{g.grant_step, g.sim_time_ns, 0.0};
    if (p_->consume != nullptr) {  // a pipelined actuator served step by step (run.schedule, real time)
      consume(g, in);
      call(p_, "produce", [&] { return p_->produce(p_->pipeline_user, &grant, &out); });
    } else {
      call(p_, "step", [&] { return p_->force_step(p_->step_user, &grant, &command, &out); });
    }
    return force_wire(g, out, in);
  }

  void consume(const qcar_StepGrant& g, const Delivered<qcar_ForceSample>& in) override {
    const InCallback in_callback;
    const qcar_grant grant = grant_of(g);
    const qcar_force command = command_of(in);
    call(p_, "consume", [&] { return p_->consume(p_->pipeline_user, &grant, &command); });
    last_latency_ns_ = in.latency_ns;
  }
  // As qcar-actuator's: input_step is the grant's command, the latency that
  // of the last command consumed, which released this output.
  std::optional<qcar_ForceSample> output(const qcar_StepGrant& g) override {
    const InCallback in_callback;
    const qcar_grant grant = grant_of(g);
    qcar_force out{g.grant_step, g.sim_time_ns, 0.0};
    call(p_, "produce", [&] { return p_->produce(p_->pipeline_user, &grant, &out); });
    const Delivered<qcar_ForceSample> named{{}, g.input_step < 0 ? -1 : g.input_step, last_latency_ns_};
    return force_wire(g, out, named);
  }

 private:
  static qcar_force command_of(const Delivered<qcar_ForceSample>& in) {
    return {in.step, in.sample.sim_time_ns, in.sample.force_n};
  }
  qcar_participant* p_;
  std::int64_t last_latency_ns_ = -1;
};

}  // namespace

std::unique_ptr<qcar::dds::Participant> make_node(qcar_participant* p) {
  using qcar::dds::ComponentNode;
  if (p->role == QCAR_ROLE_PLANT)
    return std::make_unique<ComponentNode<qcar_ForceSample, qcar_SensorSample>>(std::make_unique<PlantCallbacks>(p),
                                                                                p->options);
  if (p->role == QCAR_ROLE_CONTROLLER)
    return std::make_unique<ComponentNode<qcar_SensorSample, qcar_ForceSample>>(
        std::make_unique<ControllerCallbacks>(p), p->options);
  return std::make_unique<ComponentNode<qcar_ForceSample, qcar_ForceSample>>(std::make_unique<ActuatorCallbacks>(p),
                                                                             p->options);
}

[[noreturn]] void throw_callback_error(qcar_participant* p, const char* callback, int result) {
  std::string words = p->callback_error.empty()
                          ? std::string("the ") + callback + " callback returned " + std::to_string(result)
                          : p->callback_error;
  if (result == QCAR_BAD_INPUT) throw qcar::InputError(words);
  if (result == QCAR_INTERRUPTED) throw qcar::Interrupted(SIGINT);
  throw qcar::Error(words);
}

}  // namespace qcar::participant_library
