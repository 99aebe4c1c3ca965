// Every error qcar raises on purpose derives from qcar::Error, and its type
// decides the exit code (README, "Exit codes"):
//   InputError    bad user input (scenario, command line, CSV, a request): 2;
//   Interrupted   a terminating signal stopped the work: 128 + the signal;
//   any other     the run or the process failed: 1. They are
//     SolverError   a failing call into a C library, named, with its code;
//     RunAborted    the run cannot go on: a peer failed, left or went silent,
//                   or a component's output is not a number;
//     ProtocolError a peer's grant or sample breaks docs/protocol.md;
//     DdsError      (dds/) a failing Cyclone DDS call;
//     OutputError   (results/) a result that cannot be written.
// QCAR_DEMAND is not an error but a broken internal invariant: it aborts.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

namespace qcar {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class InputError : public Error {
 public:
  using Error::Error;
};

class SolverError : public Error {
 public:
  SolverError(const std::string& call, int code, const std::string& detail = "")
      : Error(call + " failed with code " + std::to_string(code) + (detail.empty() ? "" : " (" + detail + ")")),
        code_(code) {}
  int code() const { return code_; }

 private:
  int code_;
};

class RunAborted : public Error {
 public:
  using Error::Error;
};

class ProtocolError : public RunAborted {
 public:
  using RunAborted::RunAborted;
};

// "interrupted by SIGINT" (common/termination.hpp catches the signals).
class Interrupted : public Error {
 public:
  explicit Interrupted(int sig);
  int signal;
};

// The exit codes of every qcar program (README, "Exit codes"): 0 done, 1
// the run failed, 2 bad input, 128+N stopped by signal N.
constexpr int kExitFailed = 1;
constexpr int kExitBadInput = 2;
constexpr int exit_code_for_signal(int sig) { return 128 + sig; }

// The exit code that `e` ends a program with.
inline int exit_code_for(const std::exception& e) {
  if (dynamic_cast<const InputError*>(&e) != nullptr) return kExitBadInput;
  if (const auto* i = dynamic_cast<const Interrupted*>(&e)) return exit_code_for_signal(i->signal);
  return kExitFailed;
}

[[noreturn]] inline void demand_failed(const char* condition, const char* file, int line) {
  std::fprintf(stderr, "qcar: internal invariant violated: %s at %s:%d\n", condition, file, line);
  std::abort();
}

}  // namespace qcar

#define QCAR_DEMAND(condition) \
  ((condition) ? static_cast<void>(0) : ::qcar::demand_failed(#condition, __FILE__, __LINE__))
