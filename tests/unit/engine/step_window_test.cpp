// The step window (engine/step_window.hpp): a ring over the latest steps.
#include "engine/step_window.hpp"

#include <gtest/gtest.h>

namespace qcar {
namespace {

TEST(StepWindow, HoldsTheLatestLengthPlusOneStepsAcrossManyWraps) {
  StepWindow<std::int64_t> window(3);
  EXPECT_EQ(window.find(0), nullptr);  // empty
  for (std::int64_t k = 10; k < 50; ++k) {
    window.push(k, 100 * k);
    for (std::int64_t j = k - 6; j <= k + 1; ++j) {
      const std::int64_t* v = window.find(j);
      const bool held = j >= 10 && j >= k - 3 && j <= k;
      ASSERT_EQ(v != nullptr, held) << "step " << j << " after pushing " << k;
      if (held) {
        EXPECT_EQ(*v, 100 * j);
      }
    }
  }
}

TEST(StepWindow, ALengthOfZeroHoldsTheLastStepOnly) {
  StepWindow<int> window(0);
  window.push(0, 7);
  window.push(1, 8);
  EXPECT_EQ(window.find(0), nullptr);
  ASSERT_NE(window.find(1), nullptr);
  EXPECT_EQ(*window.find(1), 8);
}

}  // namespace
}  // namespace qcar
