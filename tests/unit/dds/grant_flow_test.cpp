// The node's flow without DDS entities (dds/grant_server.hpp): the two
// cursors over its grants, parked writes and the records hold rule.
#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "dds/entities.hpp"
#include "dds/grant_server.hpp"

namespace qcar::dds {
namespace {

qcar_StepGrant grant(std::int64_t step, std::int32_t action = qcar_ACTION_ACTUATOR_APPLY) {
  qcar_StepGrant g{};
  g.grant_step = step;
  g.action = action;
  return g;
}

std::int64_t step_of(const qcar_StepGrant* g) { return g == nullptr ? -1 : g->grant_step; }

TEST(GrantCursors, WithALeadOfTwoAnOutputLeavesTwoStepsBeforeItsOwnInput) {
  GrantCursors cursors;
  cursors.set_lead(2);
  for (int k = 0; k < 5; ++k) cursors.add(grant(k));
  // Outputs 0 and 1 need no input (k - 2 < 0): both may go before anything is consumed.
  EXPECT_EQ(step_of(cursors.next_to_consume()), 0);
  EXPECT_EQ(step_of(cursors.next_to_publish()), 0);
  cursors.published(0);
  EXPECT_EQ(step_of(cursors.next_to_publish()), 1);
  cursors.published(1);
  EXPECT_EQ(cursors.next_to_publish(), nullptr) << "output 2 needs input 0";
  cursors.consumed(0);
  EXPECT_EQ(step_of(cursors.next_to_consume()), 1);
  EXPECT_EQ(step_of(cursors.next_to_publish()), 2);
  cursors.published(2);
  EXPECT_EQ(cursors.published_ahead(), 3);
  cursors.consumed(1);
  cursors.consumed(2);
  cursors.consumed(3);
  cursors.published(3);  // its input is in: not ahead
  EXPECT_EQ(cursors.published_ahead(), 3);
  EXPECT_EQ(cursors.published_through(), 3);
  EXPECT_EQ(cursors.consumed_through(), 3);
}

TEST(GrantCursors, GrantsBothCursorsPassedAreLetGoAndTheEndComesAfterAllOfThem) {
  GrantCursors cursors;
  cursors.set_lead(1);
  cursors.add(grant(0));
  cursors.add(grant(1));
  cursors.add(grant(1, qcar_ACTION_END));
  EXPECT_EQ(cursors.granted_through(), 1);  // the END is no step
  cursors.published(0);
  EXPECT_FALSE(cursors.drop_done_and_reach_end());
  EXPECT_TRUE(cursors.holds_grant_after(0));
  // The consumption cursor lags: grant 0 stays until its input is consumed.
  cursors.consumed(0);
  EXPECT_FALSE(cursors.drop_done_and_reach_end());
  EXPECT_EQ(step_of(cursors.next_to_consume()), 1) << "held by position after letting go of grant 0";
  cursors.published(1);
  EXPECT_FALSE(cursors.holds_grant_after(1));
  EXPECT_FALSE(cursors.drop_done_and_reach_end()) << "input 1 is not consumed yet";
  EXPECT_EQ(cursors.next_to_publish(), nullptr) << "the END is no output";
  cursors.consumed(1);
  EXPECT_EQ(cursors.next_to_consume(), nullptr);
  EXPECT_TRUE(cursors.drop_done_and_reach_end());
}

TEST(GrantCursors, AGapInTheGrantsIsOfferedByPositionSoTheNodesCheckSeesIt) {
  GrantCursors cursors;
  cursors.set_lead(3);
  cursors.add(grant(0));
  cursors.add(grant(2));  // step 1's grant never came
  cursors.consumed(0);
  cursors.published(0);
  EXPECT_FALSE(cursors.drop_done_and_reach_end());
  EXPECT_EQ(step_of(cursors.next_to_consume()), 2) << "offered for step 1: the node's check names the gap";
}

TEST(GrantCursors, WithoutALeadGrantsAreTakenOneAtATimeInOrder) {
  GrantCursors cursors;
  EXPECT_TRUE(cursors.empty());
  cursors.add(grant(0));
  cursors.add(grant(1));
  EXPECT_EQ(cursors.front().grant_step, 0);
  cursors.pop_front();
  EXPECT_EQ(cursors.front().grant_step, 1);
  EXPECT_TRUE(cursors.holds_grant_after(0));
  cursors.pop_front();
  EXPECT_TRUE(cursors.empty());
  EXPECT_EQ(cursors.granted_through(), 1);
}

TEST(ParkedWrites, AWriteTheHistoryCannotTakeWaitsAndTheOnesAfterItKeepTheirOrder) {
  std::vector<int> written;
  bool full = true;
  ParkedWrites parked;
  const auto write = [&](int id) {
    return [&, id] {
      if (full) return DDS_RETCODE_TIMEOUT;
      written.push_back(id);
      return DDS_RETCODE_OK;
    };
  };
  parked.write_or_park(write(1));
  full = false;
  parked.write_or_park(write(2));  // room now, but behind 1
  EXPECT_TRUE(written.empty());
  EXPECT_EQ(parked.parked_count(), 2);
  EXPECT_TRUE(parked.retry());
  EXPECT_EQ(written, (std::vector<int>{1, 2}));
  EXPECT_TRUE(parked.empty());
  parked.write_or_park(write(3));  // nothing waiting: written at once
  EXPECT_EQ(written.back(), 3);
  EXPECT_EQ(parked.parked_count(), 2);
}

TEST(ParkedWrites, ARetryStopsAtTheFirstWriteThatStillCannotGo) {
  int calls = 0;
  ParkedWrites parked;
  parked.write_or_park([&] { return ++calls > 2 ? DDS_RETCODE_OK : DDS_RETCODE_TIMEOUT; });
  EXPECT_FALSE(parked.retry());
  EXPECT_FALSE(parked.empty());
  EXPECT_TRUE(parked.retry());
  EXPECT_EQ(calls, 3);
}

TEST(ParkedWrites, AFailingWriteIsAnErrorNotParked) {
  ParkedWrites parked;
  EXPECT_THROW(parked.write_or_park([] { return DDS_RETCODE_BAD_PARAMETER; }), DdsError);
  EXPECT_TRUE(parked.empty());
}

TEST(RecordsHoldRule, RecordsWaitAtMostHalfTheLookaheadOrForTheLastStep) {
  // lookahead 8: the orchestrator grants 4 at a time; rows from step 10
  // must leave once grants reach 14.
  EXPECT_FALSE(records_due(10, 13, 8, 1000));
  EXPECT_TRUE(records_due(10, 14, 8, 1000));
  // Odd lookahead: ceil(7/2) = 4.
  EXPECT_FALSE(records_due(10, 13, 7, 1000));
  EXPECT_TRUE(records_due(10, 14, 7, 1000));
  // The run's last step is granted: everything leaves.
  EXPECT_TRUE(records_due(998, 1000, 8, 1000));
}

}  // namespace
}  // namespace qcar::dds
