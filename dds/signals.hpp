// SIGINT/SIGTERM (and optionally SIGCHLD) wake a DDS guard condition, so
// that a process blocked on a waitset reacts at once, as in Cyclone's
// examples/roundtrip/pong.c.
#pragma once

#include <dds/dds.h>

namespace qcar::dds {

// Installs the handlers; `guard` is triggered from them. Call once.
void install_signal_guard(dds_entity_t guard, bool watch_children);

// The first terminating signal received (SIGINT or SIGTERM), or 0.
int terminating_signal();

// True once after each SIGCHLD; clears the flag.
bool take_child_event();

}  // namespace qcar::dds
