#include "actuator/transport_delay.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "common/errors.hpp"

namespace qcar {

TransportDelayActuator::TransportDelayActuator(const ActuatorConfig& config, TimeNs step_ns)
    : delay_steps_(config.delay_ns / step_ns),
      cells_(actuator_cells(config, step_ns)),
      substeps_(actuator_substeps(config, step_ns)),
      courant_(1.0),
      exact_shift_(true),
      has_lag_(config.lag_s > 0),
      limit_N_(config.limit_N) {
  QCAR_DEMAND(config.delay_ns % step_ns == 0);
  if (delay_steps_ > 0) {
    exact_shift_ = cells_ == delay_steps_ * substeps_;
    courant_ = static_cast<double>(cells_) / static_cast<double>(delay_steps_ * substeps_);
  }
  if (has_lag_) {
    const double ratio = to_seconds(step_ns) / config.lag_s;
    lag_decay_ = std::exp(-ratio);
    lag_mean_ = -std::expm1(-ratio) / ratio;
  }
  state_ = Eigen::VectorXd::Zero((delay_steps_ > 0 ? cells_ : 0) + (has_lag_ ? 1 : 0));
  if (exact_shift_ && substeps_ == 1 && delay_steps_ > 0) ring_.assign(static_cast<std::size_t>(cells_), 0.0);
}

double TransportDelayActuator::step_state(Eigen::VectorXd& s, double command_N) const {
  double delayed = command_N;
  if (delay_steps_ > 0) {
    const Eigen::Index n = cells_;
    double sum = 0;
    for (std::int64_t sub = 0; sub < substeps_; ++sub) {
      sum += s(0);
      if (exact_shift_) {
        for (Eigen::Index i = 0; i + 1 < n; ++i) s(i) = s(i + 1);
        s(n - 1) = command_N;
      } else {
        for (Eigen::Index i = 0; i + 1 < n; ++i) s(i) += courant_ * (s(i + 1) - s(i));
        s(n - 1) += courant_ * (command_N - s(n - 1));
      }
    }
    delayed = substeps_ == 1 ? sum : sum / static_cast<double>(substeps_);
  }
  return has_lag_ ? lag(s(s.size() - 1), delayed) : delayed;
}

double TransportDelayActuator::lag(double& y, double delayed) const {
  const double applied = delayed + (y - delayed) * lag_mean_;
  y = delayed + (y - delayed) * lag_decay_;
  return applied;
}

ForceSample TransportDelayActuator::apply(const ForceSample& command) {
  QCAR_DEMAND(command.step == next_step_);
  ++next_step_;
  double force = 0;
  if (!ring_.empty()) {
    // The default grid (one cell per step, Courant 1) is a pure shift: a
    // ring buffer does it in O(1) with the same numbers.
    const double delayed = ring_[ring_head_];
    ring_[ring_head_] = command.force_N;
    ring_head_ = (ring_head_ + 1) % ring_.size();
    force = has_lag_ ? lag(lag_state_, delayed) : delayed;
  } else {
    force = step_state(state_, command.force_N);
  }
  if (limit_N_ > 0) force = std::clamp(force, -limit_N_, limit_N_);
  return {command.step, command.time_ns, force};
}

double TransportDelayActuator::force_ahead(std::int64_t step) const {
  QCAR_DEMAND(step >= next_step_);
  double force = 0;
  if (!ring_.empty()) {
    // The ring without its copy: the cell that leaves at `step`, after the
    // lag has seen each one before it (zeros once past the ring's end).
    const auto cells = static_cast<std::int64_t>(ring_.size());
    const auto cell = [&](std::int64_t k) {
      const std::int64_t i = k - next_step_;
      return i < cells ? ring_[(ring_head_ + static_cast<std::size_t>(i)) % ring_.size()] : 0.0;
    };
    if (has_lag_) {
      double y = lag_state_;
      for (std::int64_t k = next_step_; k <= step; ++k) force = lag(y, cell(k));
    } else {
      force = cell(step);
    }
  } else {
    Eigen::VectorXd state = state_;
    for (std::int64_t k = next_step_; k <= step; ++k) force = step_state(state, 0.0);
  }
  if (limit_N_ > 0) force = std::clamp(force, -limit_N_, limit_N_);
  return force;
}

DiscreteLinearSystem TransportDelayActuator::linear_model(const std::function<void()>& between_columns) const {
  const Eigen::Index n = state_.size();
  DiscreteLinearSystem sys{SparseMatrix(n, n), SparseMatrix(n, 1), SparseMatrix(1, n), SparseMatrix(1, 1)};
  std::vector<Eigen::Triplet<double>> f, g, h, j;
  if (exact_shift_ && substeps_ == 1 && !has_lag_ && n > 0) {
    // The default grid: u_k = s_0, then the register shifts and U_k enters at the end.
    for (Eigen::Index i = 0; i + 1 < n; ++i) f.emplace_back(i, i + 1, 1.0);
    g.emplace_back(n - 1, 0, 1.0);
    h.emplace_back(0, 0, 1.0);
  } else {
    // Any other grid: the step map of each unit state, column by column
    // (O(n^2) time, which the finer grids' sizes keep small).
    for (Eigen::Index i = 0; i < n; ++i) {
      if (between_columns) between_columns();
      Eigen::VectorXd s = Eigen::VectorXd::Unit(n, i);
      const double out = step_state(s, 0.0);
      if (out != 0.0) h.emplace_back(0, i, out);
      for (Eigen::Index r = 0; r < n; ++r)
        if (s(r) != 0.0) f.emplace_back(r, i, s(r));
    }
    Eigen::VectorXd s = Eigen::VectorXd::Zero(n);
    j.emplace_back(0, 0, step_state(s, 1.0));
    for (Eigen::Index r = 0; r < n; ++r)
      if (s(r) != 0.0) g.emplace_back(r, 0, s(r));
  }
  sys.f.setFromTriplets(f.begin(), f.end());
  sys.g.setFromTriplets(g.begin(), g.end());
  sys.h.setFromTriplets(h.begin(), h.end());
  sys.j.setFromTriplets(j.begin(), j.end());
  return sys;
}

}  // namespace qcar
