// The fixed-memory latency histogram against exact order statistics.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

#include "results/recorder.hpp"

namespace {

TEST(LatencyHistogram, QuantilesAreWithinHalfAPercentAndMaxIsExact) {
  std::mt19937_64 random(7);
  std::lognormal_distribution<double> latency(std::log(80'000.0), 0.8);  // about 80 us, heavy tail
  qcar::LatencyHistogram histogram;
  std::vector<std::int64_t> exact;
  for (int i = 0; i < 200'000; ++i) {
    const auto ns = static_cast<std::int64_t>(latency(random));
    histogram.add(ns);
    exact.push_back(ns);
  }
  std::sort(exact.begin(), exact.end());
  const auto quantile = [&](double q) {
    return static_cast<double>(exact[static_cast<std::size_t>(q * static_cast<double>(exact.size() - 1))]) / 1e3;
  };
  const qcar::LatencyStats s = histogram.stats();
  EXPECT_EQ(s.count, 200'000);
  EXPECT_NEAR(s.median_us, quantile(0.5), 0.005 * quantile(0.5));
  EXPECT_NEAR(s.p99_us, quantile(0.99), 0.005 * quantile(0.99));
  EXPECT_DOUBLE_EQ(s.max_us, static_cast<double>(exact.back()) / 1e3);
}

// Issue #12 D15: one sample of 511.28 us printed "median 511.28, p99 510.49, max 510.49".
TEST(LatencyHistogram, OrderStatisticsStayWithinTheSamples) {
  for (const std::int64_t ns : {511'280, 510'490, 1, 7'777'777}) {
    qcar::LatencyHistogram one;
    one.add(ns);
    const qcar::LatencyStats s = one.stats();
    EXPECT_DOUBLE_EQ(s.median_us, static_cast<double>(ns) / 1e3) << ns;
    EXPECT_DOUBLE_EQ(s.p99_us, s.max_us) << ns;
  }
  qcar::LatencyHistogram two;
  two.add(100'000);
  two.add(100'100);
  const qcar::LatencyStats s = two.stats();
  EXPECT_GE(s.median_us, 100.0);
  EXPECT_LE(s.median_us, s.p99_us);
  EXPECT_LE(s.p99_us, s.max_us);
}

TEST(LatencyHistogram, EmptyAndNegativeLatencies) {
  qcar::LatencyHistogram histogram;
  EXPECT_EQ(histogram.stats().count, 0);
  histogram.add(-5'000);  // clock skew between hosts
  histogram.add(3'000);
  const qcar::LatencyStats s = histogram.stats();
  EXPECT_EQ(s.count, 2);
  EXPECT_DOUBLE_EQ(s.max_us, 3.0);
  EXPECT_LT(s.median_us, 0.01);
}

// N edges close N - 1 bins, and every sample is in one of them: the live
// view's histogram must not lose a latency beyond its last edge.
TEST(LatencyHistogram, CountsBetweenEdgesHoldEverySampleInTheirBins) {
  qcar::LatencyHistogram histogram;
  histogram.add(100);              // below the first edge: the first bin
  histogram.add(5'000);            // [1 us, 10 us)
  histogram.add(50'000);           // [10 us, 100 us)
  histogram.add(200'000'000'000);  // 200 s, beyond the last edge: the last bin
  const std::vector<std::int64_t> counts = histogram.counts_between({1e3, 1e4, 1e5});
  EXPECT_EQ(counts, (std::vector<std::int64_t>{2, 2}));
}

}  // namespace
