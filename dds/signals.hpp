// SIGINT/SIGTERM/SIGHUP/SIGQUIT (common/termination.hpp), and optionally
// SIGCHLD, wake DDS guard conditions, so that a process blocked on a
// waitset reacts at once, as in Cyclone's examples/roundtrip/pong.c.
#pragma once

#include <dds/dds.h>

#include "common/termination.hpp"

namespace qcar::dds {

// While it lives, the terminating signals (and SIGCHLD if asked) trigger
// `guard`. Several may live at once (parallel runs in one process); when
// the last that watches children goes, SIGCHLD gets back the handler it
// had before. The terminating signals stay caught (common/termination.hpp):
// a signal that arrives between two runs must still stop the program.
class SignalGuard {
 public:
  SignalGuard(dds_entity_t guard, bool watch_children);
  ~SignalGuard();
  SignalGuard(const SignalGuard&) = delete;
  SignalGuard& operator=(const SignalGuard&) = delete;

 private:
  int slot_;
  bool watch_children_;
};

using qcar::terminating_signal;

}  // namespace qcar::dds
