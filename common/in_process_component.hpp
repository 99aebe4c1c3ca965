// A component as the in-process transport (engine/) calls it: the same
// DDS-free library its node serves over DDS, acting on the stages the run's
// graph gives its role (common/run_graph.cpp). Each component folder
// defines `InProcessEntry in_process_<folder>()`; the engine lists those of
// the top CMakeLists.txt's QCAR_COMPONENTS.
#pragma once

#include <cstdint>
#include <memory>
#include <variant>
#include <vector>

#include "common/samples.hpp"
#include "common/scenario.hpp"

namespace qcar {

// What a stage consumes or produces: nothing, a state or a force
// (graph::SampleKind).
using StageSample = std::variant<std::monostate, SensorSample, ForceSample>;

class InProcessComponent {
 public:
  virtual ~InProcessComponent() = default;
  // Performs `action` at `step` on the sample the schedule delivered,
  // restamped with `step` (monostate for a stage without input); returns
  // the stage's output (monostate for none). An exception is the
  // component's error at this step.
  virtual StageSample act(std::int32_t action, std::int64_t step, const StageSample& delivered) = 0;
  // A connection beside the lockstep (the road preview). Producer: the
  // samples it has not given yet, through step `through`. Consumer: one of them.
  virtual std::vector<RoadPreviewSample> ahead_through(std::int64_t /*through*/) { return {}; }
  virtual void take_ahead(const RoadPreviewSample&) {}
};

struct InProcessEntry {
  const char* role;  // its role's name in the graph
  std::unique_ptr<InProcessComponent> (*make)(const Scenario&);
};

}  // namespace qcar
