// SIGINT/SIGTERM (and optionally SIGCHLD) wake DDS guard conditions, so
// that a process blocked on a waitset reacts at once, as in Cyclone's
// examples/roundtrip/pong.c.
#pragma once

#include <dds/dds.h>

namespace qcar::dds {

// While it lives, SIGINT/SIGTERM (and SIGCHLD if asked) trigger `guard`.
// Several may live at once (parallel runs in one process).
class SignalGuard {
 public:
  SignalGuard(dds_entity_t guard, bool watch_children);
  ~SignalGuard();
  SignalGuard(const SignalGuard&) = delete;
  SignalGuard& operator=(const SignalGuard&) = delete;

 private:
  int slot_;
};

// The first terminating signal received (SIGINT or SIGTERM), or 0.
int terminating_signal();

}  // namespace qcar::dds
