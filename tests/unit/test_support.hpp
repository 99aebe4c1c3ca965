// Shared helpers for the unit tests.
#pragma once

#include <string>
#include <vector>

#include "common/scenario.hpp"

namespace qcar::testing {

inline Scenario scenario_with(const std::vector<std::string>& overrides) { return load_scenario("", overrides); }

inline std::string paper_scenario_path() { return std::string(QCAR_SOURCE_DIR) + "/scenarios/paper.toml"; }

}  // namespace qcar::testing
