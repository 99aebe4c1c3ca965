// The lockstep loop, written once for every transport and every graph.
// Step k, t_k = k h, runs the stages of the run's graph
// (common/run_graph.cpp) in order; for the quarter car:
//   1. the plant outputs X(t_k)
//   2. the sensor link delivers a sample X_j to the controller, which
//      computes U_k from it
//   3. the command link delivers a command U_i to the actuator, which
//      outputs u_k
//   4. the plant integrates t_k -> t_{k+1}, u_k held (between rows: not
//      after the last row)
// Rows are k = 0..N, N = T/h. The network links (common/network_link.hpp)
// are the delivery schedule; without network settings they deliver j = k
// and i = k, so the loop adds no delay. The schedule names each delivered
// sample by its step stamp (-1: zero, the equilibrium); the transport
// delivers it, restamped with step k: in process from the outputs it has
// kept, over DDS from the receiver's own buffer. A transport must not
// reorder, drop or delay an exchange, so every transport gives the same
// numbers.
//
// The schedule does not depend on the data, so the loop announces it up to
// run.lookahead steps ahead (schedule()). A distributed transport sends
// it to the participants early; they then pass samples straight to each
// other and the orchestrator only collects, off the critical path.
//
// What watches the loop (the effective delay, recording, progress, qcar
// watch's progress topic) is a LockstepObserver, as in libcosim's
// observer/algorithm split. Real-time pacing is not in the loop: it is the
// DDS transport's (orchestrator/dds_transport.cpp, release()), which turns
// each stage into a grant released on the wall clock.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

#include "common/in_process_component.hpp"
#include "common/network_link.hpp"
#include "common/run_graph.hpp"
#include "common/samples.hpp"
#include "common/scenario.hpp"
#include "engine/step_window.hpp"

namespace qcar {

// How many stages and connections a graph may have (the schedule and the
// record are fixed arrays, copied at every step).
inline constexpr std::size_t kMaxStages = 8, kMaxConnections = 8;

// What the stages consume at one step: the stamp of the sample each one's
// input connection delivers (-1: zero, and for a stage without input;
// kNewestArrived in real-time pacing), and whether another row follows, so
// that the stages between rows (the plant's advance) run after it (every
// step but the last row). Its fields are set by name, not by
// position: a field added later must not shift the others (a throwaway
// component's did, and its plant never advanced).
struct StepSchedule {
  explicit StepSchedule(std::int64_t at_step = 0) : step(at_step) { input_steps.fill(-1); }
  std::int64_t step;
  std::array<std::int64_t, kMaxStages> input_steps;  // by index into graph::stages()
  bool advance = false;
};

class LockstepTransport {
 public:
  virtual ~LockstepTransport() = default;
  // Step `schedule.step`, announced in step order before that step begins;
  // the run may still end before it.
  virtual void schedule(const StepSchedule&) {}
  // Performs stage `stage` (an index into graph::stages()) of step
  // `step.step` on the sample of its input that the schedule names; returns
  // its output (monostate: the stage has none). A force's input_step says
  // which input it was computed from.
  virtual StageSample act(std::size_t stage, const StepSchedule& step) = 0;
};

// One row: every stage's output, by connection (an index into
// graph::connections()); the quarter car's by name.
struct StepRecord {
  std::array<StageSample, kMaxConnections> outputs;
  const SensorSample& sensor() const { return output<SensorSample>(graph::kSensorConnection); }
  const ForceSample& command() const { return output<ForceSample>(graph::kCommandConnection); }
  const ForceSample& applied() const { return output<ForceSample>(graph::kAppliedConnection); }
  // The output on connection `connection`; zero before it is filled.
  template <typename Sample>
  const Sample& output(int connection) const {
    static const Sample zero{};
    const Sample* s = std::get_if<Sample>(&outputs[static_cast<std::size_t>(connection)]);
    return s != nullptr ? *s : zero;
  }
};

// Watches the rows of a run, in order. An exception ends the run.
class LockstepObserver {
 public:
  virtual ~LockstepObserver() = default;
  // `rows`: how many rows the run has now, this one included.
  virtual void on_row(const StepRecord& row, std::int64_t rows) = 0;
};

struct EffectiveDelay {
  std::int64_t count = 0;  // steps where the applied force traces back to a sensor sample
  std::int64_t min_steps = 0, max_steps = 0;
  double sum_steps = 0;
  double mean_steps() const { return count > 0 ? sum_steps / static_cast<double>(count) : 0.0; }
};

// Age of the state behind u_k: k - (step of the sensor sample that produced
// the command the actuator took d_a steps earlier), from the source steps
// the receivers report they used.
class EffectiveDelayObserver final : public LockstepObserver {
 public:
  EffectiveDelayObserver(const Scenario& scenario, EffectiveDelay& into);
  void on_row(const StepRecord& row, std::int64_t rows) override;
  // The last row's age in steps; -1 when it traced back to no sensor sample.
  std::int64_t last_age_steps() const { return last_age_steps_; }

 private:
  std::int64_t actuator_steps_;
  EffectiveDelay& delay_;
  std::int64_t last_age_steps_ = -1;
  // Which sensor step each command came from, and which command step the
  // actuator took at each step.
  StepWindow<std::int64_t> command_input_steps_, applied_input_steps_;
};

struct LockstepOutcome {
  std::int64_t rows = 0;  // rows completed, k = 0..rows-1
  bool diverged = false;
  std::optional<TimeNs> diverged_at_ns;
  LinkStatistics sensor_link, command_link;
  EffectiveDelay effective_delay;  // EffectiveDelayObserver's, when one watched the run
};

// Runs rows 0..N, each shown to `observers` in order. Stops early,
// cleanly, when |x1| or |x2| exceeds run.abort_above (that row is still
// recorded) or the state is not finite (it is not). Exceptions from the
// transport or an observer propagate; rows already observed stay so, and
// `outcome` (if given) holds the statistics so far.
LockstepOutcome run_lockstep(const Scenario& scenario, LockstepTransport& transport,
                             const std::vector<LockstepObserver*>& observers, LockstepOutcome* outcome = nullptr);

// The same with the effective delay kept in the outcome and `on_row` for each row.
LockstepOutcome run_lockstep(const Scenario& scenario, LockstepTransport& transport,
                             const std::function<void(const StepRecord&)>& on_row,
                             LockstepOutcome* outcome = nullptr);

}  // namespace qcar
