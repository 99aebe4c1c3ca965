// Values by step over a sliding window of the most recent steps, and the
// sample a receiver holds: what the in-process delivery and the effective
// delay need of the past.
#pragma once

#include <cstdint>
#include <deque>

#include "common/errors.hpp"

namespace qcar {

template <typename T>
class StepWindow {
 public:
  explicit StepWindow(std::int64_t length) : length_(length + 1) {}
  void push(std::int64_t step, const T& value) {
    if (values_.empty()) first_ = step;
    values_.push_back(value);
    while (static_cast<std::int64_t>(values_.size()) > length_) {
      values_.pop_front();
      ++first_;
    }
  }
  const T* find(std::int64_t step) const {
    if (values_.empty() || step < first_ || step >= first_ + static_cast<std::int64_t>(values_.size())) return nullptr;
    return &values_[static_cast<std::size_t>(step - first_)];
  }

 private:
  std::int64_t length_;
  std::int64_t first_ = 0;
  std::deque<T> values_;
};

// A held sample may be older than the window; the one in use is kept.
template <typename T>
class HeldSample {
 public:
  const T& take(std::int64_t stamp, const StepWindow<T>& window) {
    if (stamp != stamp_) {
      const T* found = window.find(stamp);
      QCAR_DEMAND(found != nullptr);  // a fresh delivery is never older than max_delay
      stamp_ = stamp;
      value_ = *found;
    }
    return value_;
  }

 private:
  std::int64_t stamp_ = -1;
  T value_{};
};

}  // namespace qcar
