// The run's graph (common/run_graph.cpp): its rows fit together, as the loop
// and both transports assume, so that a new component's rows that do not
// are caught here rather than by a run that stalls.
#include "common/run_graph.hpp"

#include <gtest/gtest.h>

#include <set>
#include <string>

#include "engine/lockstep.hpp"
#include "test_support.hpp"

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

// Blocks (docs/protocol.md, "Blocks"): with blocks of the loop's span, each
// role's last step of a block needs of its producer exactly a last step of
// one of the producer's blocks, so every block is made whole from whole
// blocks and none waits for a part (before the phases, one grid for all
// made blocks of 36 steps stall at every block). For other blocks the run
// is the same, only slower, so this holds for the derived one.
TEST(RunGraph, BlocksOfTheLoopsSpanAreWholeForEveryRoleFromTheirProducersWholeBlocks) {
  for (const std::vector<std::string>& sets :
       {std::vector<std::string>{},
        {"network.command.delay=0.01"},
        {"network.sensor.delay=0.004"},
        {"network.sensor.delay=0.003", "network.command.delay=0.002"},
        {"actuator.cells=70", "actuator.courant=0.9"},
        {"actuator.delay=0", "controller.model_delay=0", "network.sensor.delay=0.01"}}) {
    const Scenario s = testing::scenario_with(sets);
    const std::int64_t h = s.run.step_ns, b = s.run.block;
    const std::int64_t sensor = s.network.sensor.delay_ns / h, command = s.network.command.delay_ns / h;
    const std::int64_t lead = actuator_lead_steps(s.actuator, h);
    ASSERT_EQ(b, 1 + lead + sensor + command) << ::testing::PrintToString(sets);
    // The last input each role's output k needs: the plant's state k + 1 the
    // force k, the controller's command k the state k - sensor, the
    // actuator's force k the command k - lead - command.
    struct Need {
      std::int32_t role, producer;
      std::int64_t shift;  // output k needs the producer's output k - shift
    };
    for (const Need& n : {Need{kPlant, kActuator, 1}, Need{kController, kPlant, sensor},
                          Need{kActuator, kController, lead + command}}) {
      int ends = 0;
      for (std::int64_t k = 2 * b; k < 6 * b; ++k) {
        if (!ends_block(s, n.role, k)) continue;
        ++ends;
        EXPECT_TRUE(ends_block(s, n.producer, k - n.shift))
            << role(n.role).name << "'s block ending at step " << k << " needs " << role(n.producer).name
            << "'s output " << k - n.shift << ", not the last of one of its blocks; " << ::testing::PrintToString(sets);
      }
      EXPECT_EQ(ends, 4) << role(n.role).name << ": one block end every " << b << " steps";
    }
    EXPECT_TRUE(ends_block(s, kPlant, s.run.steps()) && ends_block(s, kActuator, s.run.steps())) << "the last step";
  }
}

}  // namespace
}  // namespace qcar::graph
