// qcar-controller: the control law as a participant on libqcar-participant
// (participant/include/qcar/participant.hpp), as an outside one would be:
// sensor sample X_j in (the one its grant names), force command U_k out,
// and the road preview beside the lockstep when the run has one.
#include <algorithm>
#include <memory>
#include <optional>
#include <qcar/participant.hpp>

#include "common/errors.hpp"
#include "controller/controller.hpp"

int main(int argc, char** argv) {
  using namespace qcar;
  participant::Participant node(QCAR_ROLE_CONTROLLER);
  node.is_bad_input = [](const std::exception& e) { return dynamic_cast<const InputError*>(&e) != nullptr; };
  std::optional<Scenario> scenario;
  std::unique_ptr<Controller> controller;
  bool counts_preview = false;  // in real time, what the preview could not cover
  std::int64_t commands = 0;
  node.on_prepare([&](const participant::Config& config) {
    scenario = load_scenario_text(config.scenario_toml(), "run configuration");
    controller = make_controller(*scenario);
    counts_preview = controller->preview_steps() >= 0 && scenario->run.pacing == Pacing::kRealtime;
  });
  node.on_road_preview([&](const qcar_road& r) {
    controller->preview({r.step, r.time_ns, r.height, r.vertical_speed});
  });
  node.on_state([&](const qcar_grant& g, const qcar_state& in) {
    SensorSample state;
    state.step = g.step;            // the state of in.step, used at this step
    state.measured_step = in.step;  // -1: none, the equilibrium
    state.time_ns = g.time_ns;
    std::copy(std::begin(in.x), std::end(in.x), state.state.begin());
    state.road_height_m = in.road_height;
    state.road_vertical_speed = in.road_vertical_speed;
    const double u = controller->command(state).force_N;
    ++commands;
    if (counts_preview) {
      node.set_count("preview_short", controller->shortened_previews());
      node.set_count("preview_commands", commands);
      node.set_count("preview_horizon", controller->preview_steps());
    }
    return u;
  });
  return node.main(argc, argv);
}
