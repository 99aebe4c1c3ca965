// Conversions between the DDS-free lockstep samples (common/samples.hpp)
// and the IDL wire types. Values are copied bit for bit.
#pragma once

#include <algorithm>
#include <cstring>
#include <string>

#include "common/samples.hpp"
#include "qcar.h"

namespace qcar::dds {

inline SensorSample from_wire(const qcar_SensorSample& w) {
  SensorSample s;
  s.step = w.sample_step;
  s.time_ns = w.sim_time_ns;
  std::copy(std::begin(w.state), std::end(w.state), s.state.begin());
  s.road_height_m = w.road_height;
  s.road_vertical_speed = w.road_vertical_speed;
  return s;
}

inline ForceSample from_wire(const qcar_ForceSample& w) {
  return {w.sample_step, w.sim_time_ns, w.force_n, w.input_step};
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

// Copies into a bounded IDL string (char[N]), truncating and terminating.
template <std::size_t N>
void copy_bounded(char (&dest)[N], const std::string& text) {
  const std::size_t n = std::min(text.size(), N - 1);
  std::memcpy(dest, text.data(), n);
  dest[n] = '\0';
}

inline const char* role_name(int32_t role) {
  switch (role) {
    case qcar_ROLE_ORCHESTRATOR: return "orchestrator";
    case qcar_ROLE_PLANT: return "plant";
    case qcar_ROLE_CONTROLLER: return "controller";
    case qcar_ROLE_ACTUATOR: return "actuator";
    case qcar_ROLE_SENSOR_LINK: return "sensor link";
    case qcar_ROLE_COMMAND_LINK: return "command link";
  }
  return "unknown";
}

// The DDS Security identity a role runs as (deploy/security/make-pki.sh).
inline std::string identity_of(int32_t role) {
  switch (role) {
    case qcar_ROLE_ORCHESTRATOR: return "orchestrator";
    case qcar_ROLE_SENSOR_LINK:
    case qcar_ROLE_COMMAND_LINK: return "link";
  }
  return role_name(role);
}

// The command line that plays a role, for messages about who is missing.
inline std::string role_program(int32_t role) {
  switch (role) {
    case qcar_ROLE_SENSOR_LINK: return "qcar-link --link sensor";
    case qcar_ROLE_COMMAND_LINK: return "qcar-link --link command";
  }
  return std::string("qcar-") + role_name(role);
}

}  // namespace qcar::dds
