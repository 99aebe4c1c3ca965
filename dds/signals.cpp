#include "dds/signals.hpp"

#include <csignal>
#include <mutex>

namespace qcar::dds {
namespace {

void set_guard(long guard) { dds_set_guardcondition(static_cast<dds_entity_t>(guard), true); }

// Only wakes the waits: the launcher then reaps and checks its children.
extern "C" void on_child(int) { run_termination_hooks(); }

// SIGCHLD is ours while any guard watches children; the handler found
// before the first is put back after the last.
std::mutex g_child_mutex;
int g_child_watchers = 0;
struct sigaction g_previous_child {};

}  // namespace

SignalGuard::SignalGuard(dds_entity_t guard, bool watch_children)
    : slot_(add_termination_hook(&set_guard, static_cast<long>(guard))), watch_children_(watch_children) {
  catch_termination_signals();
  if (!watch_children_) return;
  const std::lock_guard<std::mutex> lock(g_child_mutex);
  if (g_child_watchers++ > 0) return;
  struct sigaction child {};
  child.sa_handler = on_child;
  child.sa_flags = SA_NOCLDSTOP | SA_RESTART;
  sigemptyset(&child.sa_mask);
  sigaction(SIGCHLD, &child, &g_previous_child);
}

SignalGuard::~SignalGuard() {
  if (watch_children_) {
    const std::lock_guard<std::mutex> lock(g_child_mutex);
    if (--g_child_watchers == 0) sigaction(SIGCHLD, &g_previous_child, nullptr);
  }
  remove_termination_hook(slot_);
}

}  // namespace qcar::dds
