// libqcar-participant's C API used wrongly (participant/include/qcar/participant.h):
// each misuse is refused with QCAR_BAD_USE and words, never a crash, and
// never taken for something else. Through the shared library, as a user's
// program links it.
#include <qcar/participant.h>

#include <gtest/gtest.h>

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <string>
#include <thread>

namespace {

struct Handle {
  explicit Handle(qcar_role role) : p(qcar_participant_create(role)) {}
  ~Handle() { qcar_participant_destroy(p); }
  qcar_participant* p;
};

std::string words(const Handle& h) { return qcar_participant_error(h.p); }

TEST(ParseArgs, NoArgumentsOrANullArgumentIsBadUseWithWords) {
  Handle h(QCAR_ROLE_CONTROLLER);
  char program[] = "controller";
  char* argv[] = {program, nullptr, nullptr};
  EXPECT_EQ(qcar_participant_parse_args(h.p, 0, argv), QCAR_BAD_USE);  // segfaulted
  EXPECT_NE(words(h).find("argc"), std::string::npos) << words(h);
  EXPECT_EQ(qcar_participant_parse_args(h.p, 1, nullptr), QCAR_BAD_USE);
  EXPECT_EQ(qcar_participant_parse_args(h.p, 2, argv), QCAR_BAD_USE);  // was QCAR_FAILED
  EXPECT_NE(words(h).find("argv[1] is NULL"), std::string::npos) << words(h);
  EXPECT_EQ(qcar_participant_parse_args(h.p, 1, argv), QCAR_OK);
}

TEST(SetCount, ANameThatWouldSpoilTheCountsIsRefused) {
  Handle h(QCAR_ROLE_CONTROLLER);
  for (const std::string& bad : {std::string("two words"), std::string("a=b"), std::string(""), std::string(300, 'n'),
                                std::string("tab\there")}) {
    EXPECT_EQ(qcar_participant_set_count(h.p, bad.c_str(), 1), QCAR_BAD_USE) << "'" << bad << "'";
  }
  EXPECT_EQ(qcar_participant_set_count(h.p, "samples_seen", 7), QCAR_OK);
  EXPECT_EQ(qcar_participant_set_count(h.p, "samples_seen", 8), QCAR_OK);  // replaced
}

TEST(SetCount, TheCountsFitTheirStatusOrTheNextIsRefused) {
  Handle h(QCAR_ROLE_CONTROLLER);
  int accepted = 0;
  for (int i = 0; i < 20; ++i)
    if (qcar_participant_set_count(h.p, ("count_number_" + std::to_string(i)).c_str(), 1) == QCAR_OK) ++accepted;
  EXPECT_GT(accepted, 3);
  EXPECT_LT(accepted, 20) << "every count accepted: the status would drop some silently";
}

TEST(Run, APlantWithOnlyAPrepareCallbackIsRefusedBeforeItJoins) {
  Handle h(QCAR_ROLE_PLANT);
  ASSERT_EQ(qcar_participant_on_prepare(h.p, [](void*, const qcar_config*) { return 0; }, nullptr), QCAR_OK);
  EXPECT_EQ(qcar_participant_run(h.p), QCAR_BAD_USE);
  EXPECT_NE(words(h).find("a plant needs qcar_participant_on_plant"), std::string::npos) << words(h);
}

TEST(Run, AControllerWithoutOnStateIsRefusedBeforeItJoins) {
  Handle h(QCAR_ROLE_CONTROLLER);
  ASSERT_EQ(qcar_participant_on_prepare(h.p, [](void*, const qcar_config*) { return 0; }, nullptr), QCAR_OK);
  EXPECT_EQ(qcar_participant_run(h.p), QCAR_BAD_USE);
  EXPECT_EQ(qcar_participant_exit_code(QCAR_BAD_USE, h.p), 2);
}

// interrupt() with a number that is no signal is ignored (it made the
// process exit with status 104, 1000 + 128 mod 256): the run then ends as it
// would have, here at its configuration timeout (QCAR_FAILED).
TEST(Interrupt, ANumberThatIsNoSignalIsIgnored) {
  Handle h(QCAR_ROLE_CONTROLLER);
  char program[] = "controller", run[] = "--run", name[64], timeout[] = "--config-timeout", seconds[] = "0.3";
  std::snprintf(name, sizeof name, "api-test-%d", static_cast<int>(getpid()));
  char* argv[] = {program, run, name, timeout, seconds, nullptr};
  ASSERT_EQ(qcar_participant_parse_args(h.p, 5, argv), QCAR_OK) << words(h);
  ASSERT_EQ(qcar_participant_on_state(
                h.p, [](void*, const qcar_grant*, const qcar_state*, qcar_force*) { return 0; }, nullptr),
            QCAR_OK);
  qcar_participant_interrupt(h.p, 1000);
  qcar_participant_interrupt(h.p, -3);
  const qcar_result r = qcar_participant_run(h.p);
  EXPECT_EQ(r, QCAR_FAILED) << words(h);
  EXPECT_EQ(qcar_participant_exit_code(r, h.p), 1);
}

// Two handles of one role of one run in one process share its DDS
// participant, so the run cannot tell them apart: the second is refused
// (both were accepted, and which one drove the run was chance).
TEST(Run, ASecondHandleOfTheSameRoleAndRunInOneProcessIsBadUse) {
  char name[64];
  std::snprintf(name, sizeof name, "api-twice-%d", static_cast<int>(getpid()));
  std::atomic<bool> first_running{false};
  qcar_result first_result = QCAR_OK;
  std::thread first([&] {
    Handle h(QCAR_ROLE_CONTROLLER);
    char program[] = "controller", run[] = "--run", timeout[] = "--config-timeout", seconds[] = "3";
    char* argv[] = {program, run, name, timeout, seconds, nullptr};
    qcar_participant_parse_args(h.p, 5, argv);
    qcar_participant_on_state(h.p, [](void*, const qcar_grant*, const qcar_state*, qcar_force*) { return 0; }, nullptr);
    first_running = true;
    first_result = qcar_participant_run(h.p);
  });
  while (!first_running) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // it waits for its configuration (3 s)
  Handle second(QCAR_ROLE_CONTROLLER);
  ASSERT_EQ(qcar_participant_set_run(second.p, name), QCAR_OK);
  ASSERT_EQ(qcar_participant_on_state(
                second.p, [](void*, const qcar_grant*, const qcar_state*, qcar_force*) { return 0; }, nullptr),
            QCAR_OK);
  EXPECT_EQ(qcar_participant_run(second.p), QCAR_BAD_USE);
  EXPECT_NE(words(second).find("runs a controller of run"), std::string::npos) << words(second);
  first.join();
  EXPECT_EQ(first_result, QCAR_FAILED);  // its configuration never came
}

}  // namespace
