#include "dds/signals.hpp"

#include <csignal>

namespace qcar::dds {
namespace {

void set_guard(long guard) { dds_set_guardcondition(static_cast<dds_entity_t>(guard), true); }

// Only wakes the waits: the launcher then reaps and checks its children.
extern "C" void on_child(int) { run_termination_hooks(); }

}  // namespace

SignalGuard::SignalGuard(dds_entity_t guard, bool watch_children)
    : slot_(add_termination_hook(&set_guard, static_cast<long>(guard))) {
  catch_termination_signals();
  if (watch_children) {
    struct sigaction child {};
    child.sa_handler = on_child;
    child.sa_flags = SA_NOCLDSTOP | SA_RESTART;
    sigemptyset(&child.sa_mask);
    sigaction(SIGCHLD, &child, nullptr);
  }
}

SignalGuard::~SignalGuard() { remove_termination_hook(slot_); }

}  // namespace qcar::dds
