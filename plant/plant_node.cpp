// qcar-plant: the quarter-car plant as a DDS participant. Its binding:
// applied force u_k in, sensor sample X_k out; it samples at each step and
// advances on the force its grant names.
#include <memory>
#include <optional>
#include <vector>

#include "dds/participant_main.hpp"
#include "plant/plant.hpp"

namespace qcar {
namespace {

class PlantBinding final : public dds::Binding<qcar_ForceSample, qcar_SensorSample> {
 public:
  std::int32_t role() const override { return qcar_ROLE_PLANT; }
  void prepare(const Scenario& scenario) override {
    plant_.emplace(scenario);
  }
  // The road ahead for a DBC that previews it. Sampling step k: the road
  // through k + P, each step once.
  std::vector<RoadPreviewSample> previews_for(const qcar_StepGrant& g, std::int64_t through) override {
    if (g.action != qcar_ACTION_PLANT_SAMPLE) return {};
    return plant_->road_preview_through(through);
  }
  std::int64_t lead_steps() const override { return plant_->lead_steps(); }

  // SAMPLE k, ADVANCE k, SAMPLE k + 1, ...: both name the step the state is at.
  std::int64_t next_grant_step(std::int64_t) const override { return plant_->step(); }

  std::optional<qcar_SensorSample> act(const qcar_StepGrant& g, const dds::Delivered<qcar_ForceSample>& in) override {
    if (g.action == qcar_ACTION_PLANT_ADVANCE) {
      plant_->advance({g.grant_step, g.sim_time_ns, in.sample.force_n});
      // Reported with the next sample: the input its state last consumed.
      last_input_step_ = in.step;
      last_input_latency_ns_ = in.latency_ns;
      return std::nullopt;
    }
    qcar_SensorSample out{};
    dds::to_wire(plant_->sample(g.grant_step), out);
    out.input_step = last_input_step_;
    out.input_latency_ns = last_input_latency_ns_;
    return out;
  }

 private:
  std::optional<QuarterCarPlant> plant_;
  std::int64_t last_input_step_ = -1;
  std::int64_t last_input_latency_ns_ = -1;
};

}  // namespace
}  // namespace qcar

int main(int argc, char** argv) {
  return qcar::dds::participant_main<qcar_ForceSample, qcar_SensorSample>(
      qcar_ROLE_PLANT, argc, argv, [] { return std::make_unique<qcar::PlantBinding>(); });
}
