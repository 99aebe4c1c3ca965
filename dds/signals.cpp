#include "dds/signals.hpp"

#include <csignal>

namespace qcar::dds {
namespace {

volatile std::sig_atomic_t g_signal = 0;
volatile std::sig_atomic_t g_child = 0;
dds_entity_t g_guard = 0;

extern "C" void on_terminate(int sig) {
  if (g_signal == 0) g_signal = sig;
  if (g_guard > 0) dds_set_guardcondition(g_guard, true);
}

extern "C" void on_child(int) {
  g_child = 1;
  if (g_guard > 0) dds_set_guardcondition(g_guard, true);
}

}  // namespace

void install_signal_guard(dds_entity_t guard, bool watch_children) {
  g_guard = guard;
  struct sigaction action {};
  action.sa_handler = on_terminate;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  if (watch_children) {
    struct sigaction child {};
    child.sa_handler = on_child;
    child.sa_flags = SA_NOCLDSTOP | SA_RESTART;
    sigemptyset(&child.sa_mask);
    sigaction(SIGCHLD, &child, nullptr);
  }
}

int terminating_signal() { return g_signal; }

bool take_child_event() {
  if (g_child == 0) return false;
  g_child = 0;
  return true;
}

}  // namespace qcar::dds
