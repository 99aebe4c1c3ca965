// What the DBC's two strategies (controller/delay_predictor.hpp,
// controller/road_compensation.hpp) share, computed once per controller:
// the vehicle's model, the step's zero-order hold, the modelled delay, and
// the one history of the commands U.
#pragma once

#include <cstddef>
#include <vector>

#include "common/linear.hpp"
#include "common/scenario.hpp"

namespace qcar {

// Fixed-capacity history of past commands: at(j) is U_{k-j}, j = 1..capacity.
class CommandHistory {
 public:
  explicit CommandHistory(std::size_t capacity) : values_(capacity, 0.0) {}
  double at(std::size_t j) const { return values_[(newest_ + values_.size() - (j - 1)) % values_.size()]; }
  void push(double u) {
    if (values_.empty()) return;
    newest_ = (newest_ + 1) % values_.size();
    values_[newest_] = u;
  }
  std::size_t capacity() const { return values_.size(); }

 private:
  std::vector<double> values_;
  std::size_t newest_ = 0;
};

struct DbcModel {
  explicit DbcModel(const Scenario& s);

  VehicleParams vehicle;
  Matrix4 a;
  Vector4 b;
  double step_s;
  std::size_t delay_steps;  // d = D / h, D = controller.model_delay
  Matrix4 phi;              // e^{A h}
  Vector4 gamma;            // int_0^h e^{A s} ds B
};

}  // namespace qcar
