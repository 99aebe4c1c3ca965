// Shared helpers for the unit tests.
#pragma once

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "common/errors.hpp"
#include "common/scenario.hpp"
#include "engine/in_process_transport.hpp"
#include "engine/lockstep.hpp"

namespace qcar::testing {

inline Scenario scenario_with(const std::vector<std::string>& overrides) { return load_scenario("", overrides); }

// Body displacement x2 at every row of the in-process loop.
inline std::vector<double> body_displacement(const Scenario& s) {
  InProcessTransport transport(s);
  std::vector<double> x2;
  run_lockstep(s, transport, [&](const StepRecord& r) { x2.push_back(r.sensor.state[1]); });
  return x2;
}

// Runs f, expects InputError, returns its message.
template <typename F>
std::string input_error(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError thrown";
  return "";
}

inline std::string paper_scenario_path() { return std::string(QCAR_SOURCE_DIR) + "/scenarios/paper.toml"; }

}  // namespace qcar::testing
