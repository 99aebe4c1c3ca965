// Linear stability of the sampled closed loop with constant delays.
// The lifted state is  xi_k = [X_k; controller memory; link delays; actuator state],
// each block taken from its component's own linear_model(), plant by ZOH:
//   U_k = Hc c_k + Jc X_k,  u_k = Ha a_k + Ja U_k,  X_{k+1} = Phi X_k + Gamma u_k.
// The loop is stable iff the spectral radius of xi_{k+1} = M xi_k is below 1.
// Saturation (actuator.limit) is ignored: the analysis is linear.
#pragma once

#include <Eigen/Dense>
#include <optional>
#include <string>
#include <vector>

#include "common/linear.hpp"

#include "common/scenario.hpp"

namespace qcar {

struct StabilityReport {
  bool analysed = false;  // false: too large or not converged, and `note` says which
  double spectral_radius = 0;
  bool stable = false;
  Eigen::Index lifted_states = 0;
  std::string note;
};

// Beyond this the analysis is skipped with a note (memory and time).
inline constexpr std::int64_t kMaxLiftedStates = 400'000;

// Sparse: delay lines are shift registers.
SparseMatrix lifted_closed_loop(const Scenario& scenario);
// Dense eigenvalues up to a few hundred states, sparse Arnoldi (Spectra)
// for the few of largest magnitude above.
StabilityReport analyse_stability(const Scenario& scenario);

struct DelayInterval {
  std::int64_t first_steps, last_steps;  // inclusive
};

struct DelayMarginReport {
  std::int64_t scenario_delay_steps = 0;
  std::vector<DelayInterval> stable_intervals;  // actuator delays (whole steps) with a stable loop
  // The stable interval containing the scenario's actuator delay, if any.
  std::optional<DelayInterval> around_scenario;
};

// Scans actuator.delay = 0..max_steps steps, everything else as in the scenario.
DelayMarginReport discrete_delay_margin(const Scenario& scenario, std::int64_t max_steps);

// Extra constant delay on one network link ("sensor" or "command") on top
// of the scenario's, everything else fixed: the largest n such that extra
// delays 0..n all keep the loop stable; -1 when the scenario itself is
// unstable; max_steps when the scan found no limit.
std::int64_t extra_link_delay_tolerated(const Scenario& scenario, const std::string& link, std::int64_t max_steps);

// Continuous-time SFC loop L(s) = -K (sI - A)^{-1} B, closed by u(t - tau).
struct ContinuousMarginReport {
  bool stable_without_delay = false;
  bool has_crossover = false;        // false: |L(jw)| < 1 everywhere, any delay is tolerated
  double crossover_rad_per_s = 0;    // the crossover that limits the delay
  double phase_margin_deg = 0;
  double delay_margin_s = 0;         // phase margin / crossover frequency
};

ContinuousMarginReport continuous_sfc_delay_margin(const Scenario& scenario);

}  // namespace qcar
