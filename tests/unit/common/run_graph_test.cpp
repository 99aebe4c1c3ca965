// The run's graph (common/run_graph.cpp): its rows fit together, as the loop
// and both transports assume, so that a new component's rows that do not
// are caught here rather than by a run that stalls.
#include "common/run_graph.hpp"

#include <gtest/gtest.h>

#include <set>
#include <string>

#include "engine/lockstep.hpp"

namespace qcar::graph {
namespace {

bool is_role(std::int32_t number) {
  for (const Role& r : roles())
    if (r.number == number) return true;
  return false;
}

TEST(RunGraph, EveryLockstepConnectionIsProducedAndConsumedByOneStageOfItsEnds) {
  const auto& all = connections();
  for (std::size_t c = 0; c < all.size(); ++c) {
    const Connection& connection = all[c];
    EXPECT_TRUE(is_role(connection.producer) && is_role(connection.consumer)) << connection.name;
    if (connection.relay != 0) {
      EXPECT_TRUE(is_role(connection.relay)) << connection.name;
    }
    int producing = 0, consuming = 0;
    for (const Stage& s : stages()) {
      if (s.output == static_cast<int>(c)) {
        ++producing;
        EXPECT_EQ(s.role, connection.producer) << connection.name << ": produced by another role's stage";
      }
      if (s.input == static_cast<int>(c)) {
        ++consuming;
        EXPECT_EQ(s.role, connection.consumer) << connection.name << ": consumed by another role's stage";
      }
    }
    const bool lockstep = connection.ahead_steps == nullptr;
    EXPECT_EQ(producing, lockstep ? 1 : 0) << connection.name;
    EXPECT_EQ(consuming, lockstep ? 1 : 0) << connection.name;
    if (lockstep) {
      EXPECT_NE(connection.kind, SampleKind::kRoadPreview) << connection.name;
    }
  }
}

TEST(RunGraph, StagesFitTheLoopsSchedule) {
  const auto& all = stages();
  ASSERT_FALSE(all.empty());
  EXPECT_LE(all.size(), kMaxStages);
  EXPECT_LE(connections().size(), kMaxConnections);
  // Stage 0 opens a row: it has no input, and produces the row's first output.
  EXPECT_EQ(all.front().input, -1);
  EXPECT_GE(all.front().output, 0);
  EXPECT_FALSE(all.front().between_rows);
  std::set<std::pair<std::int32_t, std::int32_t>> seen;
  bool between = false;
  for (const Stage& s : all) {
    EXPECT_TRUE(is_role(s.role));
    EXPECT_TRUE(seen.insert({s.role, s.action}).second) << "action " << s.action << " twice for role " << s.role;
    // Stages between rows come last: the row is complete before them.
    if (between) {
      EXPECT_TRUE(s.between_rows) << "a row stage after a stage between rows";
    }
    between = between || s.between_rows;
  }
}

TEST(RunGraph, TheQuarterCarsRowIsNamed) {
  EXPECT_EQ(connections()[static_cast<std::size_t>(kSensorConnection)].kind, SampleKind::kState);
  EXPECT_EQ(connections()[static_cast<std::size_t>(kCommandConnection)].kind, SampleKind::kForce);
  EXPECT_EQ(connections()[static_cast<std::size_t>(kAppliedConnection)].kind, SampleKind::kForce);
  EXPECT_THROW(connection_index("no such"), Error);
  EXPECT_THROW(role_named("no such"), Error);
}

}  // namespace
}  // namespace qcar::graph
