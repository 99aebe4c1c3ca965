#include "dds/signals.hpp"

#include <atomic>
#include <csignal>
#include <mutex>
#include <stdexcept>

namespace qcar::dds {
namespace {

constexpr int kSlots = 64;
volatile std::sig_atomic_t g_signal = 0;
std::atomic<dds_entity_t> g_guards[kSlots];
std::mutex g_install_mutex;

void trigger_all() {
  for (auto& guard : g_guards) {
    const dds_entity_t g = guard.load();
    if (g > 0) dds_set_guardcondition(g, true);
  }
}

extern "C" void on_terminate(int sig) {
  if (g_signal == 0) g_signal = sig;
  trigger_all();
}

// Only wakes the waits: the launcher then reaps and checks its children.
extern "C" void on_child(int) { trigger_all(); }

}  // namespace

SignalGuard::SignalGuard(dds_entity_t guard, bool watch_children) : slot_(-1) {
  std::lock_guard<std::mutex> lock(g_install_mutex);
  for (int i = 0; i < kSlots && slot_ < 0; ++i) {
    dds_entity_t empty = 0;
    if (g_guards[i].compare_exchange_strong(empty, guard)) slot_ = i;
  }
  if (slot_ < 0) throw std::runtime_error("more than 64 concurrent runs in one process");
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

SignalGuard::~SignalGuard() { g_guards[slot_].store(0); }

int terminating_signal() { return g_signal; }

}  // namespace qcar::dds
