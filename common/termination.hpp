// SIGINT, SIGTERM, SIGHUP and SIGQUIT end a run cleanly: the handler only
// records the first signal and wakes a watcher thread, which runs the
// registered hooks (e.g. setting a DDS guard condition, so that a blocked
// wait reacts at once). Loops check terminating_signal() and stop with what
// they have recorded.
#pragma once

#include <chrono>
#include <functional>
#include <string>

#include "common/errors.hpp"  // Interrupted

namespace qcar {

// Installs the handlers (idempotent, thread-safe).
void catch_termination_signals();

// The first terminating signal received, or 0.
int terminating_signal();

// "SIGINT", "SIGTERM", ...; "signal N" for others.
std::string signal_name(int sig);

// Hooks the watcher thread runs after a signal (not in the handler, so they
// may take locks); at most 64 at once. Returns the slot for
// remove_termination_hook, after which the hook is no longer running.
using TerminationHook = void (*)(long arg);
int add_termination_hook(TerminationHook hook, long arg);
void remove_termination_hook(int slot);
// Has the watcher run every hook; async-signal-safe (for other handlers
// that must wake the same waits, e.g. SIGCHLD). Needs catch_termination_signals().
void run_termination_hooks();

// Runs `teardown` (a process's last step, its outcome already decided and
// reported) on this thread. If it has not returned within `deadline`, a
// watchdog prints `timeout_message` on stderr and ends the process with
// `exit_code` at once. `teardown` must not throw.
void finish_within(std::chrono::seconds deadline, const std::string& timeout_message, int exit_code,
                   const std::function<void()>& teardown);

}  // namespace qcar
