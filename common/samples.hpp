// The values exchanged inside one lockstep step, free of any transport.
// The DDS wire types (idl/) carry the same fields plus routing metadata.
#pragma once

#include <array>
#include <cstdint>
#include <limits>

#include "common/time.hpp"

namespace qcar {

// A delivery schedule's source step in real-time pacing: the receiver takes
// the newest sample that has arrived by its deadline and reports which one.
inline constexpr std::int64_t kNewestArrived = -2;

// SensorSample::measured_step not given: the state was measured at `step`.
inline constexpr std::int64_t kMeasuredAtStep = std::numeric_limits<std::int64_t>::min();

// Plant -> controller: X(t_k) and the road at t_k.
struct SensorSample {
  std::int64_t step = 0;
  TimeNs time_ns = 0;
  // The plant step the state was measured at. At the controller, which acts
  // at `step`, it names the sample a delayed link delivered (the same one
  // again while the link holds it), or -1 for none (the equilibrium before
  // the first delivery); the transports fill it in.
  std::int64_t measured_step = kMeasuredAtStep;
  std::array<double, 4> state{};  // x1, x2, x1', x2'
  double road_height_m = 0;
  double road_vertical_speed = 0;
};

// Plant -> controller, with controller.road = "preview": the road at
// t_step, measured ahead of the car (sampling step k, the plant sends k + P).
struct RoadPreviewSample {
  std::int64_t step = 0;
  TimeNs time_ns = 0;
  double road_height_m = 0;
  double road_vertical_speed = 0;
};

// Controller -> actuator (U_k) and actuator -> plant (u_k).
struct ForceSample {
  std::int64_t step = 0;
  TimeNs time_ns = 0;
  double force_N = 0;
  // The step stamp of the input it was computed from (-1: zero, the
  // equilibrium), as the receiver actually used it.
  std::int64_t input_step = -1;
};

}  // namespace qcar
