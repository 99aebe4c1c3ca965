// Lockstep transport that calls the component libraries directly, in this
// process, through the entries of the top CMakeLists.txt's QCAR_COMPONENTS
// (common/in_process_component.hpp), and delivers each connection's
// samples from the outputs it has kept, as the schedule names them. Same
// components and the same loop as the DDS run, and the same words when a
// component fails ("the plant reported an error at step 12: ..."), as the
// orchestrator says of a participant over DDS.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/in_process_component.hpp"
#include "common/run_graph.hpp"
#include "engine/lockstep.hpp"
#include "engine/step_window.hpp"

namespace qcar {

// Every component's entry (generated from QCAR_COMPONENTS by engine/CMakeLists.txt).
const std::vector<InProcessEntry>& in_process_components();

class InProcessTransport final : public LockstepTransport {
 public:
  explicit InProcessTransport(const Scenario& scenario);

  StageSample act(std::size_t stage, const StepSchedule& step) override;

  // The component playing `role` (a role's name in the graph); Error for none.
  const InProcessComponent& component(const std::string& role) const;

 private:
  // What a connection can still deliver: its outputs up to its longest delay back.
  struct Kept {
    StepWindow<StageSample> window;
    HeldSample<StageSample> held;
    StageSample delivered;  // what the consumer is handed at this step
  };
  // A connection beside the lockstep that the scenario uses.
  struct Ahead {
    InProcessComponent* producer;
    std::int32_t consumer;
    std::int64_t horizon_steps;
  };
  // A stage as this transport performs it, resolved once.
  struct Performed {
    const graph::Stage* stage;
    InProcessComponent* component;
    const char* role;                 // for its errors
    graph::SampleKind input_kind;     // when it has an input
    std::vector<const Ahead*> ahead;  // what it takes beside the lockstep first
  };
  InProcessComponent& player(std::int32_t role) const;
  const StageSample& delivered(const Performed& p, std::int64_t stamp, std::int64_t step);

  TimeNs step_ns_;
  std::vector<std::pair<std::int32_t, std::unique_ptr<InProcessComponent>>> components_;  // by role number
  std::vector<Kept> kept_;                                                                // by connection
  std::vector<Ahead> ahead_;
  std::vector<Performed> stages_;  // by stage
};

}  // namespace qcar
