// Shared helpers for the unit tests.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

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
  run_lockstep(s, transport, [&](const StepRecord& r) { x2.push_back(r.sensor().state[1]); });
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

// A directory of the test's own under the system's temporary folder,
// "qcar_<pid>_<name>", removed if it is there: named by the pid, so that two
// suites running at once (a local run beside CI) keep apart.
inline std::string fresh_temp_dir(const std::string& name) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("qcar_" + std::to_string(getpid()) + "_" + name);
  std::filesystem::remove_all(dir);
  return dir.string();
}

inline std::string paper_scenario_path() { return std::string(QCAR_SOURCE_DIR) + "/scenarios/paper.toml"; }

}  // namespace qcar::testing
