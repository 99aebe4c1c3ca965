#include <gtest/gtest.h>

#include <cmath>

#include "results/comfort.hpp"

namespace qcar {
namespace {

TEST(WkWeighting, GainMatchesIso2631Table) {
  // ISO 2631-1:1997 Table 3, Wk factors (x 1000): 0.5 Hz 418, 1 Hz 482, 2 Hz 531.
  EXPECT_NEAR(wk_gain(0.5), 0.418, 0.005);
  EXPECT_NEAR(wk_gain(1.0), 0.482, 0.005);
  EXPECT_NEAR(wk_gain(2.0), 0.531, 0.005);
  // Most weight between 4 and 8 Hz, where the body is most sensitive.
  EXPECT_GT(wk_gain(6.3), wk_gain(1.0));
  EXPECT_GT(wk_gain(6.3), wk_gain(31.5));
}

TEST(WkWeighting, WeightedRmsOfASineIsAmplitudeTimesGainOverRoot2) {
  for (double f : {1.0, 5.0, 20.0}) {
    WkWeightedRms rms(0.001);
    constexpr double amplitude = 2.0;
    // 40 s of signal; only the last 20 s, after the 0.4 Hz high-pass has settled, count.
    for (int k = 0; k < 40000; ++k) {
      if (k == 20000) rms.restart_average();
      rms.push(amplitude * std::sin(2 * 3.14159265358979 * f * k * 0.001));
    }
    EXPECT_NEAR(rms.rms(), amplitude * wk_gain(f) / std::sqrt(2.0), 0.01 * amplitude * wk_gain(f)) << f << " Hz";
  }
}

}  // namespace
}  // namespace qcar
