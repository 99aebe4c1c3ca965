// Run names become DDS partitions ("qcar.<name>"), where '*', '?', '[' and
// '\' are wildcards: a run named "*" would join every other run. So a run
// name is 1..64 characters of [A-Za-z0-9._-] (docs/protocol.md, "Run names").
#pragma once

#include <cstddef>
#include <string>

namespace qcar {

inline constexpr std::size_t kMaxRunNameLength = 64;

// Empty when `name` is a valid run name, else what is wrong with it.
std::string run_name_problem(const std::string& name);

// Throws InputError naming `option` (e.g. "--run") and the problem.
void check_run_name(const std::string& name, const std::string& option);

}  // namespace qcar
