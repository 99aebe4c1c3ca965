// CLI11 validators shared by every program's command line (header-only:
// only the programs' mains include it, and they link CLI11).
#pragma once

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <string>

#include "common/run_name.hpp"

namespace qcar {

// A run name (common/run_name.hpp): 1..64 of [A-Za-z0-9._-].
inline CLI::Validator run_name_validator() {
  return CLI::Validator(
      [](std::string& name) {
        const std::string problem = run_name_problem(name);
        return problem.empty() ? problem : "the run name " + problem;
      },
      "NAME");
}

// A duration in seconds: finite and within [min_s, max_s] ("nan" and
// "1e300" are refused; the bounds print as people write them).
inline CLI::Validator seconds_validator(double min_s, double max_s, bool zero_allowed = false) {
  return CLI::Validator(
      [=](std::string& text) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        char bounds[96];
        if (zero_allowed)
          std::snprintf(bounds, sizeof bounds, "0 or a number of seconds in [%g, %g]", min_s, max_s);
        else
          std::snprintf(bounds, sizeof bounds, "a number of seconds in [%g, %g]", min_s, max_s);
        if (end == text.c_str() || *end != '\0' || !std::isfinite(v)) return "'" + text + "' is not " + bounds;
        if (zero_allowed && v == 0) return "";
        if (v < min_s || v > max_s) return "'" + text + "' is out of range: expected " + bounds;
        return "";
      },
      "SECONDS");
}

// Upper bound of every timeout and interval: a week.
inline constexpr double kMaxTimeoutS = 7 * 24 * 3600.0;

}  // namespace qcar
