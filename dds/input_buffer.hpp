// A component's input samples, buffered by step until a grant names one
// (the delivery schedule): the sample a grant names, the equilibrium (-1),
// or in real time the newest that has arrived by now. A sample already
// handed on is held for the steps that name it again (a held sample), even
// after it left the buffer.
#pragma once

#include <cstdint>
#include <map>
#include <string>

#include "common/errors.hpp"
#include "common/samples.hpp"
#include "dds/binding.hpp"

namespace qcar::dds {

template <typename Wire>
class InputBuffer {
 public:
  // retention_steps: how long a sample stays deliverable fresh (the link's
  // longest delay in steps, plus one); hold_on_missing: in real time,
  // whether a step with no new sample keeps the last one.
  void configure(std::int64_t retention_steps, bool hold_on_missing) {
    retention_steps_ = retention_steps;
    hold_on_missing_ = hold_on_missing;
  }
  std::int64_t retention_steps() const { return retention_steps_; }

  // Whether step `step` is buffered already or is the held one (a repeat).
  bool has(std::int64_t step) const { return samples_.count(step) > 0 || step == held_step_; }
  // Whether a grant naming `input_step` can be served now.
  bool ready_for(std::int64_t input_step) const {
    return input_step < 0 || input_step == held_step_ || samples_.count(input_step) > 0;
  }

  // A received sample, its send-to-receive latency and when it counts as
  // arrived (later than now by an injected wall-clock delay).
  void add(const Wire& sample, std::int64_t latency_ns, std::int64_t available_ns) {
    samples_[sample.sample_step] = {sample, latency_ns, available_ns};
  }

  // The sample that grant `grant_step` names: -1 is zero (the equilibrium);
  // kNewestArrived (real time) is the newest that has arrived by `now_ns`.
  // ProtocolError for a step never received.
  Delivered<Wire> take(std::int64_t grant_step, std::int64_t input_step, std::int64_t now_ns) {
    // Samples older than the link's longest delay can no longer be delivered fresh.
    samples_.erase(samples_.begin(), samples_.lower_bound(grant_step - retention_steps_));
    if (input_step == kNewestArrived) {
      auto newest = samples_.end();
      for (auto it = samples_.begin(); it != samples_.end() && it->first <= grant_step; ++it)
        if (it->second.available_ns <= now_ns) newest = it;
      if (newest != samples_.end() && newest->first > held_step_) {
        held_ = newest->second;
        held_step_ = newest->first;
      } else if (!hold_on_missing_ || held_step_ < 0) {
        return {};
      }
      return {held_.sample, held_step_, held_.latency_ns};
    }
    if (input_step < 0) return {};
    if (input_step != held_step_) {
      const auto it = samples_.find(input_step);
      if (it == samples_.end())
        throw ProtocolError("grant for step " + std::to_string(grant_step) + " names input step " +
                            std::to_string(input_step) + ", which was never received");
      held_ = it->second;
      held_step_ = input_step;
    }
    return {held_.sample, input_step, held_.latency_ns};
  }

 private:
  struct Buffered {
    Wire sample{};
    std::int64_t latency_ns = -1;  // send to receive, wall clock
    std::int64_t available_ns = 0;  // when it counts as arrived
  };
  std::map<std::int64_t, Buffered> samples_;  // by step
  Buffered held_{};
  std::int64_t held_step_ = -1;
  std::int64_t retention_steps_ = 1;
  bool hold_on_missing_ = true;
};

}  // namespace qcar::dds
