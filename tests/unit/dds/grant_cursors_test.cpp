// The node's two cursors over its grants (dds/grant_cursors.hpp), without DDS.
#include "dds/grant_cursors.hpp"

#include <gtest/gtest.h>

#include <cstdint>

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

}  // namespace
}  // namespace qcar::dds
