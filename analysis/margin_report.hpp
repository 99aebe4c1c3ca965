// `qcar margin`'s report: the delay margins of a scenario's loop, as text
// (docs/road-aware-dbc.md and the README quote its lines).
#pragma once

#include <cstdint>
#include <string>

#include "common/scenario.hpp"

namespace qcar {

// The scenario's stable actuator delays over 0..max_steps, its interval
// around the scenario's delay, the paper's DBC beside a road term, the extra
// delay each link tolerates, and SFC's continuous margin.
std::string margin_report(const Scenario& s, std::int64_t max_steps);

}  // namespace qcar
