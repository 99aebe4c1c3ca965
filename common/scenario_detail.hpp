// What the three parts of the scenario code share (not part of the API):
// the key table's helpers, and the road types, listed once.
//   scenario_keys.cpp     the key table, its reference and the names of enums;
//   scenario_text.cpp     TOML files, --set, and rendering values as TOML;
//   scenario.cpp          resolve(): each key checked and turned into a Scenario.
#pragma once

#include <string>
#include <utility>

#include "common/scenario.hpp"

namespace qcar::detail {

inline constexpr double kInf = 1e300;

// road.type's values, in the order the key reference lists them.
inline constexpr std::pair<RoadType, const char*> kRoadTypes[] = {
    {RoadType::kNone, "none"}, {RoadType::kBump, "bump"},       {RoadType::kStep, "step"},
    {RoadType::kSine, "sine"}, {RoadType::kIso8608, "iso8608"}, {RoadType::kCsv, "csv"},
};

const char* type_name(ValueType type);  // "a number", ...
std::string describe_allowed(const KeySpec& spec);  // ">= 0 s", "one of a b"
// The TOML table a key lives in: everything before its last dot.
std::string table_of(const std::string& key);
bool is_table(const std::string& name);
[[noreturn]] void fail_value(const std::string& origin, const std::string& key, const Value& value,
                             const std::string& problem);
// InputError naming the key and the keys (or tables) that exist.
[[noreturn]] void fail_unknown_key(const std::string& origin, const std::string& key);

}  // namespace qcar::detail
