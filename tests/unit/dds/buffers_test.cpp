// What the node holds by step, without DDS: the input buffer
// (dds/component_node.hpp) and the road-preview buffer (dds/preview_buffer.hpp).
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "common/errors.hpp"
#include "dds/component_node.hpp"
#include "dds/preview_buffer.hpp"
#include "qcar.h"

namespace qcar::dds {
namespace {

qcar_SensorSample sample(std::int64_t step) {
  qcar_SensorSample s{};
  s.sample_step = step;
  s.state[0] = static_cast<double>(step);
  return s;
}

TEST(InputBuffer, AGrantGetsTheSampleItNamesAndARepeatIsHeld) {
  InputBuffer<qcar_SensorSample> inputs;
  inputs.configure(3, true);
  EXPECT_TRUE(inputs.ready_for(-1));
  EXPECT_FALSE(inputs.ready_for(0));
  inputs.add(sample(0), 100, 0);
  ASSERT_TRUE(inputs.ready_for(0));
  const Delivered<qcar_SensorSample> first = inputs.take(1, 0, 0);
  EXPECT_EQ(first.step, 0);
  EXPECT_EQ(first.latency_ns, 100);
  // Long after it left the buffer, a grant naming it again still gets it.
  const Delivered<qcar_SensorSample> held = inputs.take(50, 0, 0);
  EXPECT_EQ(held.step, 0);
  EXPECT_EQ(held.sample.state[0], 0.0);
  EXPECT_TRUE(inputs.has(0));
}

TEST(InputBuffer, TheEquilibriumIsZeroAndAStepNeverReceivedIsAProtocolError) {
  InputBuffer<qcar_SensorSample> inputs;
  const Delivered<qcar_SensorSample> none = inputs.take(0, -1, 0);
  EXPECT_EQ(none.step, -1);
  EXPECT_EQ(none.sample.state[0], 0.0);
  EXPECT_THROW(inputs.take(5, 4, 0), ProtocolError);
}

TEST(InputBuffer, InRealTimeTheNewestArrivedIsUsedAndHeldUntilANewerArrives) {
  InputBuffer<qcar_SensorSample> inputs;
  inputs.configure(10, true);
  inputs.add(sample(3), 0, 1'000);
  inputs.add(sample(4), 0, 5'000);  // delayed on the wall clock
  EXPECT_EQ(inputs.take(5, kNewestArrived, 2'000).step, 3);
  EXPECT_EQ(inputs.take(6, kNewestArrived, 3'000).step, 3);  // held
  EXPECT_EQ(inputs.take(7, kNewestArrived, 6'000).step, 4);
}

TEST(InputBuffer, WithoutHoldAStepWithNothingNewUsesZero) {
  InputBuffer<qcar_SensorSample> inputs;
  inputs.configure(10, false);
  EXPECT_EQ(inputs.take(0, kNewestArrived, 0).step, -1);
}

RoadPreviewSample preview(std::int64_t step) {
  RoadPreviewSample p;
  p.step = step;
  p.road_height_m = 0.001 * static_cast<double>(step);
  return p;
}

TEST(PreviewBuffer, InLockstepAStepWaitsForItsWholeHorizonAndGetsItInOrder) {
  PreviewBuffer previews;
  previews.configure(false, 2);
  previews.add(0, preview(0), 0);
  previews.add(2, preview(2), 0);
  EXPECT_FALSE(previews.ready_for(0));  // step 1 missing
  previews.add(1, preview(1), 0);
  ASSERT_TRUE(previews.ready_for(0));
  std::vector<std::int64_t> handed;
  previews.hand_on(0, 0, [&](const RoadPreviewSample& p) { handed.push_back(p.step); });
  EXPECT_EQ(handed, (std::vector<std::int64_t>{0, 1, 2}));
  EXPECT_EQ(previews.handed_on_through(), 2);
  EXPECT_FALSE(previews.ready_for(1));
  EXPECT_THROW(previews.hand_on(1, 0, [](const RoadPreviewSample&) {}), ProtocolError);
}

TEST(PreviewBuffer, InRealTimeWhatHasArrivedIsUsedAndWhatIsTooLateIsDropped) {
  PreviewBuffer previews;
  previews.configure(true, 1);
  EXPECT_TRUE(previews.ready_for(0));
  previews.add(0, preview(0), 100);
  previews.add(1, preview(1), 900);  // not yet arrived at 500
  std::vector<std::int64_t> handed;
  const auto take = [&](const RoadPreviewSample& p) { handed.push_back(p.step); };
  previews.hand_on(0, 500, take);
  EXPECT_EQ(handed, (std::vector<std::int64_t>{0}));
  previews.add(2, preview(2), 0);
  previews.hand_on(2, 1'000, take);  // step 1 came too late for step 2: dropped
  EXPECT_EQ(handed, (std::vector<std::int64_t>{0, 2}));
}

}  // namespace
}  // namespace qcar::dds
