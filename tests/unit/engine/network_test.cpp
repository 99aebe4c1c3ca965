#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "engine/in_process_transport.hpp"
#include "engine/lockstep.hpp"
#include "common/network_link.hpp"
#include "test_support.hpp"

namespace qcar {
namespace {

using testing::scenario_with;

struct Trajectory {
  std::vector<std::array<double, 4>> states;
  std::vector<double> applied, command;
  LockstepOutcome outcome;
};

Trajectory simulate(const Scenario& s) {
  InProcessTransport transport(s);
  Trajectory t;
  t.outcome = run_lockstep(s, transport, [&](const StepRecord& r) {
    t.states.push_back(r.sensor().state);
    t.applied.push_back(r.applied().force_N);
    t.command.push_back(r.command().force_N);
  });
  return t;
}

TEST(NetworkDelay, CommandLinkDelayEqualsALongerActuatorDelayExactly) {
  for (const char* controller : {"controller.type=sfc", "controller.type=dbc"}) {
    const auto linked = simulate(scenario_with({controller, "actuator.delay=0.02", "network.command.delay=0.007"}));
    const auto longer = simulate(scenario_with({controller, "actuator.delay=0.027"}));
    EXPECT_EQ(linked.states, longer.states) << controller;
    EXPECT_EQ(linked.applied, longer.applied) << controller;
    EXPECT_EQ(linked.outcome.effective_delay.min_steps, 27);
    EXPECT_EQ(linked.outcome.effective_delay.max_steps, 27);
  }
}

TEST(NetworkDelay, SensorAndCommandDelaysOfTheSameSizeAreEquivalentForSfc) {
  const auto sensor = simulate(scenario_with({"controller.type=sfc", "actuator.delay=0.01", "network.sensor.delay=0.006"}));
  const auto command =
      simulate(scenario_with({"controller.type=sfc", "actuator.delay=0.01", "network.command.delay=0.006"}));
  EXPECT_EQ(sensor.states, command.states);
  EXPECT_EQ(sensor.applied, command.applied);
  EXPECT_NE(sensor.command, command.command) << "the command itself is computed at different times";
  EXPECT_DOUBLE_EQ(sensor.outcome.effective_delay.mean_steps(), 16.0);
}

TEST(NetworkDelay, NoNetworkSettingsAddNoDelay) {
  const auto t = simulate(scenario_with({"controller.type=sfc", "actuator.delay=0"}));
  EXPECT_EQ(t.outcome.effective_delay.min_steps, 0);
  EXPECT_EQ(t.outcome.effective_delay.max_steps, 0);
  EXPECT_EQ(t.command, t.applied);
}

TEST(NetworkDelay, SeededJitterAndLossRepeatExactlyAndDifferAcrossSeeds) {
  const std::vector<std::string> random_links = {
      "network.sensor.jitter=gamma", "network.sensor.jitter_mean=0.003", "network.sensor.jitter_std=0.002",
      "network.command.loss=gilbert_elliott", "network.command.ge_good_to_bad=0.05",
      "network.command.ge_bad_to_good=0.3"};
  auto with_seed = [&](const char* seed) {
    auto o = random_links;
    o.push_back(seed);
    return simulate(scenario_with(o));
  };
  const auto a = with_seed("run.seed=11"), b = with_seed("run.seed=11"), c = with_seed("run.seed=12");
  EXPECT_EQ(a.states, b.states);
  EXPECT_EQ(a.outcome.command_link.lost, b.outcome.command_link.lost);
  EXPECT_GT(a.outcome.command_link.lost, 0);
  EXPECT_NE(a.states, c.states);
  EXPECT_NE(derive_seed(11, "network.sensor"), derive_seed(11, "network.command"));
}

struct Moments {
  const char* name;
  JitterType type;
  double mean, sd;
};

class JitterDistribution : public ::testing::TestWithParam<Moments> {};

TEST_P(JitterDistribution, SampleMeanAndVarianceMatchTheory) {
  // Normal is checked far from its truncation at 0, where theory is N(mean, sd).
  const auto& m = GetParam();
  RandomStream random(2024);
  constexpr int kDraws = 400000;
  double sum = 0, sum_sq = 0;
  for (int i = 0; i < kDraws; ++i) {
    const double v = draw_jitter_s(m.type, m.mean, m.sd, random);
    ASSERT_GE(v, 0.0);
    sum += v;
    sum_sq += v * v;
  }
  const double mean = sum / kDraws, variance = sum_sq / kDraws - mean * mean;
  const double expected_variance = m.type == JitterType::kExponential ? m.mean * m.mean : m.sd * m.sd;
  // Five standard errors of the sample mean and a 2 % band on the variance.
  EXPECT_NEAR(mean, m.mean, 5 * std::sqrt(expected_variance / kDraws)) << m.name;
  EXPECT_NEAR(variance, expected_variance, 0.02 * expected_variance) << m.name;
}

INSTANTIATE_TEST_SUITE_P(All, JitterDistribution,
                         ::testing::Values(Moments{"uniform", JitterType::kUniform, 0.004, 0.001},
                                           Moments{"normal", JitterType::kNormal, 0.010, 0.002},
                                           Moments{"exponential", JitterType::kExponential, 0.003, 0.0},
                                           Moments{"lognormal", JitterType::kLognormal, 0.005, 0.002},
                                           Moments{"gamma", JitterType::kGamma, 0.004, 0.003}),
                         [](const auto& test) { return std::string(test.param.name); });

NetworkLinkConfig link_config(LossType loss, double p, bool hold, bool use_out_of_order, JitterType jitter) {
  NetworkLinkConfig c;
  c.name = "test";
  c.loss = loss;
  c.loss_probability = p;
  c.hold_on_missing = hold;
  c.use_out_of_order = use_out_of_order;
  c.jitter = jitter;
  c.jitter_mean_s = 0.004;
  c.jitter_std_s = 0.004;
  c.max_delay_ns = 50'000'000;
  c.seed = 99;
  return c;
}

TEST(NetworkLink, LossWithHoldNeverDeliversASampleTwiceAsNew) {
  for (bool use_out_of_order : {false, true}) {
    NetworkLink link(link_config(LossType::kBernoulli, 0.3, true, use_out_of_order, JitterType::kExponential),
                     1'000'000);
    std::set<std::int64_t> fresh;
    std::optional<std::int64_t> previous;
    for (std::int64_t k = 0; k < 5000; ++k) {
      link.send(k);
      const Delivery d = link.receive(k);
      if (d.fresh) {
        EXPECT_TRUE(fresh.insert(*d.stamp).second) << "stamp " << *d.stamp << " delivered as new twice";
        if (!use_out_of_order && previous) {
          EXPECT_GT(*d.stamp, *previous) << "drop policy went back in time";
        }
      } else {
        EXPECT_EQ(d.stamp, previous) << "hold must repeat the last sample";
      }
      if (d.stamp) {
        EXPECT_LE(*d.stamp, k) << "a sample cannot arrive before it is sent";
      }
      previous = d.stamp;
    }
    EXPECT_GT(link.statistics().lost, 1000);
  }
}

TEST(NetworkLink, ZeroPolicyUsesZeroWhenNothingNewArrives) {
  NetworkLink link(link_config(LossType::kBernoulli, 0.5, false, false, JitterType::kNone), 1'000'000);
  int zeros = 0;
  for (std::int64_t k = 0; k < 1000; ++k) {
    link.send(k);
    const Delivery d = link.receive(k);
    EXPECT_EQ(d.stamp.has_value(), d.fresh);
    if (d.stamp) {
      EXPECT_EQ(*d.stamp, k);
    }
    zeros += !d.stamp;
  }
  EXPECT_EQ(zeros, link.statistics().lost);
}

TEST(NetworkLink, ZeroBeforeTheFirstDelivery) {
  NetworkLinkConfig c;
  c.delay_ns = 3'000'000;
  NetworkLink link(c, 1'000'000);
  for (std::int64_t k = 0; k < 6; ++k) {
    link.send(k);
    const Delivery d = link.receive(k);
    if (k < 3) {
      EXPECT_FALSE(d.stamp.has_value());
    } else {
      EXPECT_EQ(*d.stamp, k - 3);
    }
  }
}

TEST(NetworkLink, SamplesBeyondMaxDelayAreLost) {
  NetworkLinkConfig c = link_config(LossType::kNone, 0, true, false, JitterType::kExponential);
  c.max_delay_ns = 5'000'000;
  NetworkLink link(c, 1'000'000);
  for (std::int64_t k = 0; k < 2000; ++k) link.send(k);
  EXPECT_GT(link.statistics().lost, 0);
  EXPECT_LE(link.statistics().delay_max_steps, 5);
}

TEST(NetworkLink, SequenceTraceIsPlayedBackInOrder) {
  NetworkLinkConfig c;
  c.trace_delay_s = {0.002, 0.0, 0.001};
  NetworkLink link(c, 1'000'000);
  for (std::int64_t k = 0; k < 6; ++k) link.send(k);
  EXPECT_EQ(link.statistics().delay_min_steps, 0);
  EXPECT_EQ(link.statistics().delay_max_steps, 2);
  EXPECT_DOUBLE_EQ(link.statistics().mean_delay_steps(), 1.0);
}

// A trace delay far beyond max_delay (1e300 s) is lost, as qcar-link drops
// it, not wrapped into an integer that arrives at once.
TEST(NetworkLink, AnEnormousTraceDelayIsLostNotArrivedAtOnce) {
  NetworkLinkConfig c;
  c.max_delay_ns = 1'000'000'000;
  c.trace_delay_s = {0.002, 1e300, 0.001};
  NetworkLink link(c, 1'000'000);
  for (std::int64_t k = 0; k < 3000; ++k) link.send(k);
  EXPECT_EQ(link.statistics().lost, 1000);
  EXPECT_EQ(link.statistics().delay_min_steps, 1);
  EXPECT_EQ(link.statistics().delay_max_steps, 2);
  EXPECT_DOUBLE_EQ(link.statistics().mean_delay_steps(), 1.5);
}

}  // namespace
}  // namespace qcar
