// RAII wrapper around SUNDIALS CVODE for small linear ODEs
//   dx/dt = f(t, x)  with a constant Jacobian df/dx,
// used in one of two ways (not both on one integrator):
//   integrate(): one lockstep interval [t0, t1] per call, for a right-hand
//     side with an input held over the interval: the solver is
//     reinitialised (not recreated) at t0 rather than integrating across
//     the input's jump;
//   start() then advance_to(): one trajectory under a fixed right-hand side
//     without jumps, never restarted: CVODE keeps its order and step size
//     (up to a bound) and each advance_to() interpolates inside its last
//     step (CV_NORMAL).
// Throws SolverError carrying the CVODE call and flag.
#pragma once

#include <Eigen/Dense>
#include <memory>

namespace qcar {

class OdeRightHandSide {
 public:
  virtual ~OdeRightHandSide() = default;
  // Pure: writes dx/dt at (t, x) into dxdt.
  virtual void derivatives(double t, const double* x, double* dxdt) const = 0;
};

struct CvodeSettings {
  double rtol = 1e-10;
  double atol = 1e-12;
  long max_internal_steps = 100000;
};

// Work done so far, summed over integrate() calls.
struct CvodeStatistics {
  long intervals = 0;   // integrate() or advance_to() calls
  long steps = 0;       // internal steps
  long rhs_evals = 0;   // right-hand-side evaluations
};

class CvodeIntegrator {
 public:
  CvodeIntegrator(const Eigen::MatrixXd& jacobian, const CvodeSettings& settings);
  ~CvodeIntegrator();
  CvodeIntegrator(const CvodeIntegrator&) = delete;
  CvodeIntegrator& operator=(const CvodeIntegrator&) = delete;

  // Advances x (in/out, length n) from t0 to t1 under rhs.
  // The intervals are alike: every one starts with the initial step CVODE
  // estimated for the first, which saves the estimate's RHS evaluations.
  void integrate(const OdeRightHandSide& rhs, double t0, double t1, double* x);

  // A trajectory from x0 (length n) at t0 under rhs, which must outlive it,
  // in internal steps of at most max_step: a forcing that starts late would
  // otherwise be stepped over from rest.
  void start(const OdeRightHandSide& rhs, double t0, const double* x0, double max_step);
  // Its state at t1 (> the last t) into x.
  void advance_to(double t1, double* x);

  const CvodeStatistics& statistics() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace qcar
