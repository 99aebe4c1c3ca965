#include "common/run_name.hpp"

#include <cstdio>

#include "common/errors.hpp"

namespace qcar {

std::string run_name_problem(const std::string& name) {
  if (name.empty()) return "is empty";
  if (name.size() > kMaxRunNameLength)
    return "has " + std::to_string(name.size()) + " characters, more than " + std::to_string(kMaxRunNameLength);
  for (const char c : name) {
    const bool safe = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
                      c == '_' || c == '-';
    if (safe) continue;
    char shown[16];
    if (c > ' ' && c < 127)
      std::snprintf(shown, sizeof shown, "'%c'", c);
    else
      std::snprintf(shown, sizeof shown, "byte 0x%02x", static_cast<unsigned char>(c));
    return std::string("contains ") + shown +
           " (allowed: letters, digits, '.', '_' and '-'; DDS partitions treat '*', '?' and '[' as wildcards)";
  }
  return "";
}

void check_run_name(const std::string& name, const std::string& option) {
  const std::string problem = run_name_problem(name);
  if (!problem.empty()) throw InputError(option + " '" + name + "': the run name " + problem);
}

}  // namespace qcar
