// Conversions between the DDS-free lockstep samples (common/samples.hpp)
// and the IDL wire types, bit for bit, the checks a received sample must
// pass, and an input as a grant delivers it with the force computed from it.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>

#include "common/errors.hpp"
#include "common/run_graph.hpp"
#include "common/samples.hpp"
#include "qcar.h"

namespace qcar::dds {

inline SensorSample from_wire(const qcar_SensorSample& w) {
  SensorSample s;
  s.step = w.sample_step;
  s.measured_step = w.sample_step;
  s.time_ns = w.sim_time_ns;
  std::copy(std::begin(w.state), std::end(w.state), s.state.begin());
  s.road_height_m = w.road_height;
  s.road_vertical_speed = w.road_vertical_speed;
  return s;
}

inline ForceSample from_wire(const qcar_ForceSample& w) {
  return {w.sample_step, w.sim_time_ns, w.force_n, w.input_step};
}

inline RoadPreviewSample from_wire(const qcar_RoadPreview& w) {
  return {w.sample_step, w.sim_time_ns, w.road_height, w.road_vertical_speed};
}

inline void to_wire(const RoadPreviewSample& s, qcar_RoadPreview& w) {
  w.sample_step = s.step;
  w.sim_time_ns = s.time_ns;
  w.road_height = s.road_height_m;
  w.road_vertical_speed = s.road_vertical_speed;
}

inline void to_wire(const SensorSample& s, qcar_SensorSample& w) {
  w.sample_step = s.step;
  w.sim_time_ns = s.time_ns;
  std::copy(s.state.begin(), s.state.end(), std::begin(w.state));
  w.road_height = s.road_height_m;
  w.road_vertical_speed = s.road_vertical_speed;
}

inline void to_wire(const ForceSample& s, qcar_ForceSample& w) {
  w.sample_step = s.step;
  w.sim_time_ns = s.time_ns;
  w.force_n = s.force_N;
}

// The topic descriptor idlc generates for a wire type.
template <typename Wire>
struct WireType;
template <>
struct WireType<qcar_SensorSample> {
  static const dds_topic_descriptor_t* descriptor() { return &qcar_SensorSample_desc; }
  // Several of them for the orchestrator (docs/protocol.md, "Records in batches").
  using Records = qcar_SensorRecords;
  static const dds_topic_descriptor_t* records_descriptor() { return &qcar_SensorRecords_desc; }
};
template <>
struct WireType<qcar_ForceSample> {
  static const dds_topic_descriptor_t* descriptor() { return &qcar_ForceSample_desc; }
  using Records = qcar_ForceRecords;
  static const dds_topic_descriptor_t* records_descriptor() { return &qcar_ForceRecords_desc; }
};
template <>
struct WireType<qcar_SensorRecords> {
  static const dds_topic_descriptor_t* descriptor() { return &qcar_SensorRecords_desc; }
};
template <>
struct WireType<qcar_ForceRecords> {
  static const dds_topic_descriptor_t* descriptor() { return &qcar_ForceRecords_desc; }
};

// The most steps one records sample holds (idl/qcar.idl's bound).
inline constexpr std::int64_t kMaxRecordBatch = 64;
// The user data (QoS) of an output writer whose participant sends its
// outputs to the orchestrator in records samples instead.
inline constexpr const char* kRecordsUserData = "qcar.records";
// On a consumer's input reader: it also reads its producer's records topic
// and takes its inputs from the blocks there (docs/protocol.md, "Blocks").
inline constexpr const char* kBlocksUserData = "qcar.blocks";
// On a participant's grant reader: it also reads StepGrants on its role's
// grant blocks topic, and takes its grants from there when they come so.
inline constexpr const char* kGrantBlocksUserData = "qcar.grant_blocks";
// The most grants one StepGrants sample holds (idl/qcar.idl's bound).
inline constexpr std::size_t kMaxGrantBlock = 256;

template <>
struct WireType<qcar_RoadPreview> {
  static const dds_topic_descriptor_t* descriptor() { return &qcar_RoadPreview_desc; }
};

// Calls f with a value of the wire type that carries a lockstep
// connection's samples (graph::Connection::kind): the one choice of type
// the graph's rows leave to DDS code.
template <typename F>
void with_wire_type(graph::SampleKind kind, F&& f) {
  switch (kind) {
    case graph::SampleKind::kState:
      return f(qcar_SensorSample{});
    case graph::SampleKind::kForce:
      return f(qcar_ForceSample{});
    case graph::SampleKind::kRoadPreview:
      break;
  }
  throw Error("a connection beside the lockstep has no lockstep wire type");
}

// Copies into a bounded IDL string (char[N]), truncating and terminating.
template <std::size_t N>
void copy_bounded(char (&dest)[N], const std::string& text) {
  const std::size_t n = std::min(text.size(), N - 1);
  std::memcpy(dest, text.data(), n);
  dest[n] = '\0';
}

namespace detail {

inline std::string describe(const char* name, double value) {
  char text[64];
  std::snprintf(text, sizeof text, "%s = %g", name, value);
  return text;
}

}  // namespace detail

// The first non-finite value of a sample, as "state[2] = nan"; empty when all are finite.
inline std::string first_non_finite(const qcar_SensorSample& s) {
  static const char* const kState[] = {"state[0]", "state[1]", "state[2]", "state[3]"};
  for (int i = 0; i < 4; ++i)
    if (!std::isfinite(s.state[i])) return detail::describe(kState[i], s.state[i]);
  if (!std::isfinite(s.road_height)) return detail::describe("road_height", s.road_height);
  if (!std::isfinite(s.road_vertical_speed)) return detail::describe("road_vertical_speed", s.road_vertical_speed);
  return "";
}

inline std::string first_non_finite(const qcar_RoadPreview& s) {
  if (!std::isfinite(s.road_height)) return detail::describe("road_height", s.road_height);
  if (!std::isfinite(s.road_vertical_speed)) return detail::describe("road_vertical_speed", s.road_vertical_speed);
  return "";
}

inline std::string first_non_finite(const qcar_ForceSample& s) {
  return std::isfinite(s.force_n) ? "" : detail::describe("force_n", s.force_n);
}

// A sample with a non-finite value ends the run with an error naming it
// (`what`: "a received sample", "its output", ...).
template <typename Wire>
void require_finite(const Wire& sample, const char* what) {
  const std::string bad = first_non_finite(sample);
  if (!bad.empty())
    throw ProtocolError(std::string(what) + " for step " + std::to_string(sample.sample_step) +
                        " has a non-finite value: " + bad);
}

// An input sample as a grant delivers it.
template <typename Wire>
struct Delivered {
  Wire sample{};                 // zeros for none (the equilibrium)
  std::int64_t step = -1;        // the step stamp taken; -1: none
  std::int64_t latency_ns = -1;  // its send-to-receive wall time; -1: none
};

// A force computed from `input`, on the wire: it names the sample it
// consumed and that sample's latency (docs/protocol.md).
template <typename InputWire>
qcar_ForceSample force_output(const ForceSample& force, const Delivered<InputWire>& input) {
  qcar_ForceSample out{};
  to_wire(force, out);
  out.input_step = input.step;
  out.input_latency_ns = input.latency_ns;
  return out;
}

}  // namespace qcar::dds
