// The three error tiers of the project:
//  1. InputError: bad user input (scenario, command line, CSV). Exit code 2.
//  2. QCAR_DEMAND: a broken internal invariant; aborts loudly.
//  3. SolverError: a failing call into a C library, with the call's name
//     and its return code.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

namespace qcar {

class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class SolverError : public std::runtime_error {
 public:
  SolverError(const std::string& call, int code, const std::string& detail = "")
      : std::runtime_error(call + " failed with code " + std::to_string(code) +
                           (detail.empty() ? "" : " (" + detail + ")")),
        code_(code) {}
  int code() const { return code_; }

 private:
  int code_;
};

[[noreturn]] inline void demand_failed(const char* condition, const char* file, int line) {
  std::fprintf(stderr, "qcar: internal invariant violated: %s at %s:%d\n", condition, file, line);
  std::abort();
}

}  // namespace qcar

#define QCAR_DEMAND(condition) \
  ((condition) ? static_cast<void>(0) : ::qcar::demand_failed(#condition, __FILE__, __LINE__))
