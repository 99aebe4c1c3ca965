#include <gtest/gtest.h>

#include <csignal>

#include "dds/signals.hpp"

namespace qcar::dds {
namespace {

extern "C" void custom_child_handler(int) {}

sighandler_t child_handler() {
  struct sigaction now {};
  sigaction(SIGCHLD, nullptr, &now);
  return now.sa_handler;
}

// A launcher's guard takes SIGCHLD only while it lives: the program's own
// handler is back afterwards, also with guards overlapping.
TEST(SignalGuard, GivesSigchldBackToTheHandlerItFound) {
  struct sigaction custom {};
  custom.sa_handler = custom_child_handler;
  sigemptyset(&custom.sa_mask);
  struct sigaction original {};
  ASSERT_EQ(sigaction(SIGCHLD, &custom, &original), 0);
  {
    const SignalGuard first(0, true);  // the guard is only set on a signal: no DDS entity needed
    EXPECT_NE(child_handler(), &custom_child_handler);
    {
      const SignalGuard second(0, true);
      EXPECT_NE(child_handler(), &custom_child_handler);
    }
    EXPECT_NE(child_handler(), &custom_child_handler) << "the first guard still watches its children";
  }
  EXPECT_EQ(child_handler(), &custom_child_handler);
  sigaction(SIGCHLD, &original, nullptr);
}

}  // namespace
}  // namespace qcar::dds
