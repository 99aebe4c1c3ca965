// Values by step over a sliding window of the most recent steps, and the
// sample a receiver holds: what the in-process delivery and the effective
// delay need of the past.
#pragma once

#include <cstdint>
#include <vector>

#include "common/errors.hpp"

namespace qcar {

// A ring over consecutive steps: a push is the step after the last one, and
// nothing is allocated once it holds `length` + 1 values (a deque allocated
// and freed a block every few steps, a tenth of a loop's time). It grows to
// that size only as values come, so a long max_delay costs no memory up front.
template <typename T>
class StepWindow {
 public:
  explicit StepWindow(std::int64_t length) : capacity_(static_cast<std::size_t>(length + 1)) {}
  void push(std::int64_t step, const T& value) {
    if (count_ == 0 && values_.empty()) base_ = step;
    if (count_ == 0) first_ = step;
    const std::size_t slot = slot_of(first_ + static_cast<std::int64_t>(count_));
    if (slot == values_.size()) {
      values_.push_back(value);
    } else {
      values_[slot] = value;
    }
    if (count_ < capacity_) {
      ++count_;
    } else {
      ++first_;  // the oldest was overwritten
    }
  }
  const T* find(std::int64_t step) const {
    if (count_ == 0 || step < first_ || step >= first_ + static_cast<std::int64_t>(count_)) return nullptr;
    return &values_[slot_of(step)];
  }

 private:
  std::size_t slot_of(std::int64_t step) const { return static_cast<std::size_t>(step - base_) % capacity_; }

  std::size_t capacity_;
  std::int64_t base_ = 0;   // the first step ever pushed: slot 0
  std::int64_t first_ = 0;  // the oldest step held
  std::size_t count_ = 0;
  std::vector<T> values_;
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
