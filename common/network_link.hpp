// One network link of the delivery schedule: which sample the receiver
// consumes at each step. Runs in virtual time, so a delayed run stays
// deterministic and every transport gives the same result.
//
// Sample k (sent at step k) is lost, or arrives at step k + n_k with
//   n_k = delay + round((jitter_k + trace_k) / h),  lost when n_k h > max_delay.
// At step k the receiver uses the newest sample that has arrived; an older
// one arriving late is dropped (out_of_order = drop) or used (use). When no
// new sample arrives it holds the last one (on_missing = hold) or uses zero.
// Before the first delivery it uses zero (the equilibrium).
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <random>

#include "common/scenario.hpp"

namespace qcar {

// Seeded random numbers whose values depend only on the seed: mt19937_64's
// output is fixed by the standard, and every conversion here is explicit.
class RandomStream {
 public:
  explicit RandomStream(std::uint64_t seed) : engine_(seed) {}
  double uniform();          // [0, 1)
  double standard_normal();  // Box-Muller
  double gamma(double shape);

 private:
  std::mt19937_64 engine_;
};

// One jitter draw in seconds (>= 0) from the link's distribution:
//   uniform on mean +- sqrt(3) std; normal(mean, std) truncated at 0;
//   exponential(mean); lognormal and gamma with the given mean and std.
double draw_jitter_s(JitterType type, double mean_s, double std_s, RandomStream& random);

struct Delivery {
  std::optional<std::int64_t> stamp;  // the sample to use; none: use zero
  bool fresh = false;                 // it arrived at this step and is newer than the last one used
};

struct LinkStatistics {
  std::int64_t sent = 0, lost = 0, dropped_out_of_order = 0;
  std::int64_t delay_min_steps = 0, delay_max_steps = 0;
  double delay_sum_steps = 0;  // over the samples not lost
  double mean_delay_steps() const {
    const auto n = sent - lost;
    return n > 0 ? delay_sum_steps / static_cast<double>(n) : 0.0;
  }
};

// One draw of a link model for one sample.
struct LinkDraw {
  bool lost;
  double extra_delay_s;  // jitter + trace on top of the constant delay, not yet quantised
};

class NetworkLink {
 public:
  NetworkLink(const NetworkLinkConfig& config, TimeNs step_ns);

  // The next sample's loss and delay. send() uses it in virtual time; in
  // real-time pacing the receiver applies it on the wall clock.
  LinkDraw draw();
  // Real-time pacing: the next sample's wall-clock delay (ns, scaled by
  // run.realtime_scale), the constant delay plus its draw; nullopt when it
  // is lost or later than max_delay. Receivers and qcar-link apply it.
  std::optional<std::int64_t> draw_wall_clock_delay_ns(double realtime_scale);

  // The producer made sample `stamp` at step `stamp`.
  void send(std::int64_t stamp);
  // What the receiver uses at step k (call once per step, after send(k)).
  Delivery receive(std::int64_t k);

  std::int64_t max_delay_steps() const { return max_delay_steps_; }
  const LinkStatistics& statistics() const { return stats_; }

 private:
  double draw_extra_delay_s();
  bool draw_lost();

  NetworkLinkConfig config_;
  double step_s_;
  std::int64_t delay_steps_, max_delay_steps_;
  RandomStream random_;
  bool bad_state_ = false;  // Gilbert-Elliott
  std::int64_t trace_index_ = 0;
  double trace_weight_sum_ = 0;
  std::multimap<std::int64_t, std::int64_t> in_flight_;  // arrival step -> stamp
  std::optional<std::int64_t> last_used_;
  LinkStatistics stats_;
};

}  // namespace qcar
