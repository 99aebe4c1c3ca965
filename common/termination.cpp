#include "common/termination.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace qcar {
namespace {

// The handler only records the signal and writes a byte to a pipe; a
// watcher thread runs the hooks. Hooks call into libraries (a DDS guard
// condition takes the entity lock): from the handler itself, that lock
// could be held by the very thread the signal interrupted, and the
// process hung for ever (a SIGTERM during dds_take, seen here).
constexpr int kSlots = 64;
volatile std::sig_atomic_t g_signal = 0;
struct Slot {
  TerminationHook hook = nullptr;
  long arg = 0;
};
Slot g_slots[kSlots];
std::mutex g_mutex;  // guards g_slots and the installation
int g_wake_pipe[2] = {-1, -1};
bool g_installed = false;

extern "C" void on_terminate(int sig) {
  if (g_signal == 0) g_signal = sig;
  run_termination_hooks();
}

void watch() {
  char buffer[64];
  for (;;) {
    const ssize_t n = ::read(g_wake_pipe[0], buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return;
    const std::lock_guard<std::mutex> lock(g_mutex);
    for (const Slot& slot : g_slots)
      if (slot.hook != nullptr) slot.hook(slot.arg);
  }
}

}  // namespace

Interrupted::Interrupted(int sig) : Error("interrupted by " + signal_name(sig)), signal(sig) {}

void catch_termination_signals() {
  const std::lock_guard<std::mutex> lock(g_mutex);
  if (g_installed) return;
  if (::pipe2(g_wake_pipe, O_CLOEXEC | O_NONBLOCK) != 0) throw Error("pipe2 failed");
  // The watcher blocks; only the handler's end stays non-blocking (a full
  // pipe already holds a wake-up).
  ::fcntl(g_wake_pipe[0], F_SETFL, 0);
  std::thread(watch).detach();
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
    if (g_slots[i].hook != nullptr) continue;
    g_slots[i] = {hook, arg};
    return i;
  }
  throw Error("more than 64 concurrent runs in one process");
}

void remove_termination_hook(int slot) {
  const std::lock_guard<std::mutex> lock(g_mutex);
  g_slots[slot] = {};
}

void run_termination_hooks() {
  // Async-signal-safe: a write to the pipe.
  const int saved = errno;
  if (g_wake_pipe[1] >= 0) {
    const char byte = 1;
    [[maybe_unused]] const ssize_t n = ::write(g_wake_pipe[1], &byte, 1);
  }
  errno = saved;
}

void finish_within(std::chrono::seconds deadline, const std::string& timeout_message, int exit_code,
                   const std::function<void()>& teardown) {
  std::mutex mutex;
  std::condition_variable finished;
  bool done = false;
  std::thread watchdog([&] {
    std::unique_lock<std::mutex> lock(mutex);
    if (finished.wait_for(lock, deadline, [&] { return done; })) return;
    std::fprintf(stderr, "%s\n", timeout_message.c_str());
    std::fflush(nullptr);
    std::_Exit(exit_code);
  });
  teardown();
  {
    const std::lock_guard<std::mutex> lock(mutex);
    done = true;
  }
  finished.notify_one();
  watchdog.join();
}

}  // namespace qcar
