// A participant's last words: its counts cross the status message and come
// back as numbers and in words; another participant's message stays as it was.
#include "dds/exit_counts.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <string>

namespace qcar::dds {
namespace {

TEST(ExitCounts, CrossTheStatusMessageAndAreSaidInWords) {
  const ExitCounts counts = {{"records_samples", 28}, {"records_batch", 37}, {"pipeline_lead", 35},
                             {"published_ahead", 997}, {"held_back", 3}};
  const std::string message = encode_exit_counts(counts);
  EXPECT_LE(message.size(), kMaxExitMessage);
  const ExitReport back = decode_exit_message(message);
  EXPECT_EQ(back.counts, counts);
  EXPECT_EQ(back.message,
            "recorded in 28 records sample(s) of up to 37 steps; pipelined with lead 35: published 997 output(s) "
            "ahead of their grant's input; held back 3 output(s) until their readers had acknowledged enough (the "
            "writer's history was full)");
}

// Every count qcar sends at once, each of 12 digits (a run of a trillion
// steps) fits; 19-digit ones do not all, and what is left out is left out
// whole, never cut into a wrong number.
TEST(ExitCounts, EveryCountQcarSendsFitsTheMessageAndWhatCannotIsLeftOutWhole) {
  const auto all_at = [](std::int64_t v) {
    return ExitCounts{{"preview_short", v},   {"preview_commands", v}, {"preview_horizon", v},
                      {"records_samples", v}, {"records_batch", v},    {"pipeline_lead", v},
                      {"published_ahead", v}, {"held_back", v}};
  };
  const ExitCounts trillion = all_at(999'999'999'999);
  EXPECT_LE(encode_exit_counts(trillion).size(), kMaxExitMessage);
  EXPECT_EQ(decode_exit_message(encode_exit_counts(trillion)).counts, trillion);
  const ExitCounts huge = all_at(9'000'000'000'000'000'000);
  const std::string message = encode_exit_counts(huge);
  EXPECT_LE(message.size(), kMaxExitMessage);
  const ExitCounts back = decode_exit_message(message).counts;
  ASSERT_LT(back.size(), huge.size());
  ASSERT_GT(back.size(), 0u);
  EXPECT_TRUE(std::equal(back.begin(), back.end(), huge.begin()));
}

TEST(ExitCounts, ARelayAndThePreviewAreSaidAsBefore) {
  EXPECT_EQ(describe_exit_counts({{"relayed", 830}, {"dropped", 171}, {"in_flight", 0}}),
            "relayed 830 samples, dropped 171");
  EXPECT_EQ(describe_exit_counts({{"relayed", 830}, {"dropped", 171}, {"in_flight", 2}}),
            "relayed 830 samples, dropped 171, 2 still in flight at the end");
  EXPECT_EQ(describe_exit_counts({{"preview_short", 4}, {"preview_commands", 1001}, {"preview_horizon", 17}}),
            "road preview: 4 of 1001 commands had less than 17 steps of it arrived (the estimate covered the rest)");
}

TEST(ExitCounts, ACountThisVersionDoesNotKnowIsSaidByName) {
  const ExitReport back = decode_exit_message("counts held_back=2 blocks_sent=40");
  EXPECT_EQ(back.counts, (ExitCounts{{"held_back", 2}, {"blocks_sent", 40}}));
  EXPECT_EQ(back.message,
            "held back 2 output(s) until their readers had acknowledged enough (the writer's history was full); "
            "blocks_sent 40");
}

TEST(ExitCounts, AnOlderOrAUsersMessageIsKeptAsItCameWithNoCounts) {
  for (const std::string said : {"relayed 830 samples, dropped 171", "counts of nothing", "counts x=1y", "counts",
                                 "counts =3", ""}) {
    const ExitReport back = decode_exit_message(said);
    EXPECT_TRUE(back.counts.empty()) << said;
    EXPECT_EQ(back.message, said);
  }
  EXPECT_EQ(encode_exit_counts({}), "");
}

}  // namespace
}  // namespace qcar::dds
