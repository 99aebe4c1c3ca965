// The road preview a component reads, kept by step until the step that
// needs it (PreviewBuffer); dds/grant_server.hpp serves the port.
#pragma once

#include <cstdint>
#include <functional>
#include <map>

#include "common/samples.hpp"

namespace qcar::dds {

// The road preview a component reads (controller.road = "preview";
// docs/protocol.md, "Road preview"): exogenous samples that arrive ahead of
// the lockstep, kept by step and handed on before the step that needs them.
// In lockstep every step's sample is waited for and handed on in step
// order; in real time what has arrived by then is used.
class PreviewBuffer {
 public:
  // horizon_steps: P, acting on step k needs the samples through k + P.
  void configure(bool realtime, std::int64_t horizon_steps) {
    realtime_ = realtime;
    horizon_steps_ = horizon_steps;
  }
  std::int64_t horizon_steps() const { return horizon_steps_; }
  // The last step handed on in lockstep (-1: none yet).
  std::int64_t handed_on_through() const { return handed_on_through_; }
  bool has(std::int64_t step) const { return samples_.count(step) > 0; }

  // The received sample of `step`, and when it counts as arrived.
  void add(std::int64_t step, const RoadPreviewSample& sample, std::int64_t available_ns) {
    samples_[step] = {sample, available_ns};
  }
  // Whether step `grant_step` may be acted on: its horizon's samples have
  // all come (in real time the wall clock waits for nothing).
  bool ready_for(std::int64_t grant_step) const;
  // Hands on what step `grant_step` needs, through its horizon, in step
  // order. ProtocolError for a sample missing in lockstep.
  void hand_on(std::int64_t grant_step, std::int64_t now_ns, const std::function<void(const RoadPreviewSample&)>& to);

 private:
  struct Pending {
    RoadPreviewSample sample;
    std::int64_t available_ns = 0;  // when it counts as arrived (real-time pacing)
  };
  bool realtime_ = false;
  std::int64_t horizon_steps_ = 0;
  std::map<std::int64_t, Pending> samples_;  // received, by step, not yet handed on
  std::int64_t handed_on_through_ = -1;
};

}  // namespace qcar::dds
