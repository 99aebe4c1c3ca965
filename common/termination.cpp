#include "common/termination.hpp"

#include <atomic>
#include <csignal>
#include <mutex>
#include <stdexcept>

namespace qcar {
namespace {

constexpr int kSlots = 64;
volatile std::sig_atomic_t g_signal = 0;
struct Slot {
  std::atomic<TerminationHook> hook{nullptr};
  std::atomic<long> arg{0};
};
Slot g_slots[kSlots];
std::mutex g_mutex;
bool g_installed = false;

extern "C" void on_terminate(int sig) {
  if (g_signal == 0) g_signal = sig;
  run_termination_hooks();
}

}  // namespace

Interrupted::Interrupted(int sig) : std::runtime_error("interrupted by " + signal_name(sig)), signal(sig) {}

void catch_termination_signals() {
  const std::lock_guard<std::mutex> lock(g_mutex);
  if (g_installed) return;
  struct sigaction action {};
  action.sa_handler = on_terminate;
  sigemptyset(&action.sa_mask);
  for (const int sig : {SIGINT, SIGTERM, SIGHUP, SIGQUIT}) sigaction(sig, &action, nullptr);
  g_installed = true;
}

int terminating_signal() { return g_signal; }

std::string signal_name(int sig) {
  switch (sig) {
    case SIGINT: return "SIGINT";
    case SIGTERM: return "SIGTERM";
    case SIGHUP: return "SIGHUP";
    case SIGQUIT: return "SIGQUIT";
    default: return "signal " + std::to_string(sig);
  }
}

int add_termination_hook(TerminationHook hook, long arg) {
  const std::lock_guard<std::mutex> lock(g_mutex);
  for (int i = 0; i < kSlots; ++i) {
    if (g_slots[i].hook.load() != nullptr) continue;
    g_slots[i].arg.store(arg);
    g_slots[i].hook.store(hook);
    return i;
  }
  throw std::runtime_error("more than 64 concurrent runs in one process");
}

void remove_termination_hook(int slot) {
  const std::lock_guard<std::mutex> lock(g_mutex);
  g_slots[slot].hook.store(nullptr);
}

void run_termination_hooks() {
  for (auto& slot : g_slots) {
    const TerminationHook hook = slot.hook.load();
    if (hook != nullptr) hook(slot.arg.load());
  }
}

}  // namespace qcar
