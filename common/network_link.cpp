#include "common/network_link.hpp"

#include <algorithm>
#include <cmath>

#include "common/errors.hpp"

namespace qcar {

double RandomStream::uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }

double RandomStream::standard_normal() {
  constexpr double kTwoPi = 6.283185307179586476925;
  const double u1 = 1.0 - uniform();  // (0, 1]
  const double u2 = uniform();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(kTwoPi * u2);
}

// Marsaglia and Tsang (2000); shape < 1 through the boost u^(1/shape).
double RandomStream::gamma(double shape) {
  if (shape < 1.0) return gamma(shape + 1.0) * std::pow(1.0 - uniform(), 1.0 / shape);
  const double d = shape - 1.0 / 3.0, c = 1.0 / std::sqrt(9.0 * d);
  for (;;) {
    double x, v;
    do {
      x = standard_normal();
      v = 1.0 + c * x;
    } while (v <= 0);
    v = v * v * v;
    const double u = 1.0 - uniform();
    if (std::log(u) < 0.5 * x * x + d - d * v + d * std::log(v)) return d * v;
  }
}

double draw_jitter_s(JitterType type, double mean, double sd, RandomStream& random) {
  switch (type) {
    case JitterType::kNone: return 0.0;
    case JitterType::kUniform: return mean + std::sqrt(3.0) * sd * (2.0 * random.uniform() - 1.0);
    case JitterType::kNormal:
      for (int attempt = 0; attempt < 1000; ++attempt) {
        const double v = mean + sd * random.standard_normal();
        if (v >= 0) return v;
      }
      return 0.0;  // mean far below zero: the truncated mass sits at 0
    case JitterType::kExponential: return -mean * std::log(1.0 - random.uniform());
    case JitterType::kLognormal: {
      const double s2 = std::log1p((sd * sd) / (mean * mean));
      return std::exp(std::log(mean) - 0.5 * s2 + std::sqrt(s2) * random.standard_normal());
    }
    case JitterType::kGamma: {
      const double shape = (mean * mean) / (sd * sd), scale = (sd * sd) / mean;
      return scale * random.gamma(shape);
    }
  }
  QCAR_DEMAND(false);
  return 0.0;
}

NetworkLink::NetworkLink(const NetworkLinkConfig& config, TimeNs step_ns)
    : config_(config),
      step_s_(to_seconds(step_ns)),
      delay_steps_(config.delay_ns / step_ns),
      max_delay_steps_(config.max_delay_ns / step_ns),
      random_(config.seed) {
  for (double w : config_.trace_weight) trace_weight_sum_ += w;
}

bool NetworkLink::draw_lost() {
  switch (config_.loss) {
    case LossType::kNone: return false;
    case LossType::kBernoulli: return random_.uniform() < config_.loss_probability;
    case LossType::kGilbertElliott: {
      const bool lost = random_.uniform() < (bad_state_ ? config_.ge_loss_bad : config_.ge_loss_good);
      const double flip = bad_state_ ? config_.ge_bad_to_good : config_.ge_good_to_bad;
      if (random_.uniform() < flip) bad_state_ = !bad_state_;
      return lost;
    }
  }
  return false;
}

double NetworkLink::draw_extra_delay_s() {
  double extra_s = draw_jitter_s(config_.jitter, config_.jitter_mean_s, config_.jitter_std_s, random_);
  if (!config_.trace_delay_s.empty()) {
    if (!config_.trace_histogram) {
      extra_s += config_.trace_delay_s[static_cast<std::size_t>(trace_index_++) % config_.trace_delay_s.size()];
    } else {
      double pick = random_.uniform() * trace_weight_sum_;
      std::size_t i = 0;
      while (i + 1 < config_.trace_weight.size() && pick >= config_.trace_weight[i]) pick -= config_.trace_weight[i++];
      extra_s += config_.trace_delay_s[i];
    }
  }
  return extra_s;
}

LinkDraw NetworkLink::draw() {
  // Both draws happen for every sample, so the stream stays aligned across policies.
  const bool lost = draw_lost();
  return {lost, draw_extra_delay_s()};
}

std::optional<std::int64_t> NetworkLink::draw_wall_clock_delay_ns(double realtime_scale) {
  const LinkDraw d = draw();
  const double delay_s = to_seconds(config_.delay_ns) + d.extra_delay_s;
  if (d.lost || delay_s > to_seconds(config_.max_delay_ns)) return std::nullopt;
  return static_cast<std::int64_t>(delay_s * realtime_scale * 1e9);
}

void NetworkLink::send(std::int64_t stamp) {
  ++stats_.sent;
  const LinkDraw d = draw();
  // Compared before it becomes an integer: a trace's 1e300 s would
  // overflow llround and arrive at once; it is lost, as qcar-link drops it.
  const double extra_steps = std::round(d.extra_delay_s / step_s_);
  const bool late = !(static_cast<double>(delay_steps_) + extra_steps <= static_cast<double>(max_delay_steps_));
  if (d.lost || late) {
    ++stats_.lost;
    return;
  }
  const std::int64_t delay = delay_steps_ + static_cast<std::int64_t>(extra_steps);
  const bool first = stats_.sent - stats_.lost == 1;
  stats_.delay_min_steps = first ? delay : std::min(stats_.delay_min_steps, delay);
  stats_.delay_max_steps = first ? delay : std::max(stats_.delay_max_steps, delay);
  stats_.delay_sum_steps += static_cast<double>(delay);
  in_flight_.emplace(stamp + delay, stamp);
}

Delivery NetworkLink::receive(std::int64_t k) {
  std::optional<std::int64_t> newest;
  const auto end = in_flight_.upper_bound(k);
  for (auto it = in_flight_.begin(); it != end; ++it) newest = std::max(newest.value_or(it->second), it->second);
  in_flight_.erase(in_flight_.begin(), end);

  Delivery d;
  if (newest && (config_.use_out_of_order || !last_used_ || *newest > *last_used_)) {
    last_used_ = newest;
    d.stamp = newest;
    d.fresh = true;
    return d;
  }
  if (newest) ++stats_.dropped_out_of_order;
  if (config_.hold_on_missing) d.stamp = last_used_;
  return d;
}

}  // namespace qcar
