// The plant in an in-process run (common/in_process_component.hpp).
#include "common/in_process_component.hpp"
#include "common/run_graph.hpp"
#include "plant/plant.hpp"

namespace qcar {
namespace {

class PlantComponent final : public InProcessComponent {
 public:
  explicit PlantComponent(const Scenario& scenario) : plant_(scenario) {}

  StageSample act(std::int32_t action, std::int64_t step, const StageSample& delivered) override {
    if (action == graph::kPlantSample) return plant_.sample(step);
    plant_.advance(std::get<ForceSample>(delivered));
    return {};
  }
  std::vector<RoadPreviewSample> ahead_through(std::int64_t through) override {
    return plant_.road_preview_through(through);
  }

 private:
  QuarterCarPlant plant_;
};

}  // namespace

InProcessEntry in_process_plant() {
  return {"plant",
          [](const Scenario& s) -> std::unique_ptr<InProcessComponent> { return std::make_unique<PlantComponent>(s); }};
}

}  // namespace qcar
