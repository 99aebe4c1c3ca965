// qcar-plant: the quarter-car plant as a participant on libqcar-participant
// (participant/include/qcar/participant.hpp), as an outside one would be:
// it samples at each step, advances on the applied force u_k its grant
// names, and gives the road ahead when the run previews it.
#include <algorithm>
#include <optional>
#include <qcar/participant.hpp>

#include "common/errors.hpp"
#include "plant/plant.hpp"

int main(int argc, char** argv) {
  using namespace qcar;
  participant::Participant node(QCAR_ROLE_PLANT);
  node.is_bad_input = [](const std::exception& e) { return dynamic_cast<const InputError*>(&e) != nullptr; };
  std::optional<Scenario> scenario;
  std::optional<QuarterCarPlant> plant;
  node.on_prepare([&](const participant::Config& config) {
    scenario = load_scenario_text(config.scenario_toml(), "run configuration");
    plant.emplace(*scenario);
  });
  node.on_plant(
      [&](const qcar_grant& g, qcar_state& out) {
        const SensorSample s = plant->sample(g.step);
        std::copy(s.state.begin(), s.state.end(), out.x);
        out.road_height = s.road_height_m;
        out.road_vertical_speed = s.road_vertical_speed;
      },
      [&](const qcar_grant& g, const qcar_force& in) {
        plant->advance({g.step, g.time_ns, in.force_n});
      });
  node.on_road_ahead([&](std::int64_t step) {
    const RoadPreviewSample r = plant->road_ahead(step);
    return qcar_road{r.step, r.time_ns, r.road_height_m, r.road_vertical_speed};
  });
  return node.main(argc, argv);
}
