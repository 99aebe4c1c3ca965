#include "common/cvode_integrator.hpp"

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "common/errors.hpp"

namespace qcar {
namespace {

// CVodeGetReturnFlagName returns a string the caller must free (LeakSanitizer found it).
std::string flag_name(int flag) {
  char* name = CVodeGetReturnFlagName(flag);
  std::string text = name != nullptr ? name : "unknown";
  std::free(name);
  return text;
}

void check_flag(int flag, const char* call) {
  if (flag < 0) throw SolverError(call, flag, flag_name(flag));
}

template <typename T>
T* check_handle(T* handle, const char* call) {
  if (handle == nullptr) throw SolverError(call, -1, "returned NULL");
  return handle;
}

struct ContextDeleter {
  void operator()(SUNContext ctx) const { SUNContext_Free(&ctx); }
};
struct VectorDeleter {
  void operator()(_generic_N_Vector* v) const { N_VDestroy(v); }
};
struct MatrixDeleter {
  void operator()(_generic_SUNMatrix* m) const { SUNMatDestroy(m); }
};
struct SolverDeleter {
  void operator()(_generic_SUNLinearSolver* s) const { SUNLinSolFree(s); }
};
struct CvodeDeleter {
  void operator()(void* mem) const { CVodeFree(&mem); }
};

struct CallbackData {
  const OdeRightHandSide* rhs = nullptr;
  Eigen::MatrixXd jacobian;
};

// The callbacks only unpack user_data; the model stays a pure function.
int rhs_callback(realtype t, N_Vector x, N_Vector dxdt, void* user_data) {
  const auto* data = static_cast<const CallbackData*>(user_data);
  data->rhs->derivatives(t, N_VGetArrayPointer(x), N_VGetArrayPointer(dxdt));
  return 0;
}

int jacobian_callback(realtype, N_Vector, N_Vector, SUNMatrix jac, void* user_data, N_Vector, N_Vector,
                      N_Vector) {
  const auto* data = static_cast<const CallbackData*>(user_data);
  const auto n = data->jacobian.rows();
  for (Eigen::Index c = 0; c < n; ++c)
    for (Eigen::Index r = 0; r < n; ++r) SM_ELEMENT_D(jac, r, c) = data->jacobian(r, c);
  return 0;
}

}  // namespace

struct CvodeIntegrator::Impl {
  std::unique_ptr<std::remove_pointer_t<SUNContext>, ContextDeleter> context;
  std::unique_ptr<_generic_N_Vector, VectorDeleter> state;
  std::unique_ptr<_generic_SUNMatrix, MatrixDeleter> matrix;
  std::unique_ptr<_generic_SUNLinearSolver, SolverDeleter> solver;
  std::unique_ptr<void, CvodeDeleter> memory;
  CallbackData data;
  Eigen::Index n = 0;
  realtype initial_step = 0;  // CVODE's own estimate for the first interval; 0: none yet
  enum class Use { kUnused, kIntervals, kTrajectory } use = Use::kUnused;
  realtype trajectory_time = 0;  // the last time advance_to() reached
  CvodeStatistics statistics;
  std::string last_message;  // CVODE's own words for its last error, instead of its print to stderr

  // CVode to t1 (from `from`, for the message) into state; SolverError on failure.
  void solve_to(double from, double t1) {
    realtype reached = from;
    last_message.clear();
    const int flag = CVode(memory.get(), t1, state.get(), &reached, CV_NORMAL);
    if (flag >= 0) return;
    char interval[96];
    std::snprintf(interval, sizeof interval, " integrating t = %.9g s to %.9g s", from, t1);
    throw SolverError("CVode", flag, flag_name(flag) + (last_message.empty() ? "" : ": " + last_message) + interval);
  }
};

namespace {
void keep_message(int, const char*, const char*, char* message, void* user_data) {
  static_cast<std::string*>(user_data)->assign(message != nullptr ? message : "");
}
}  // namespace

CvodeIntegrator::CvodeIntegrator(const Eigen::MatrixXd& jacobian, const CvodeSettings& settings)
    : impl_(std::make_unique<Impl>()) {
  QCAR_DEMAND(jacobian.rows() == jacobian.cols() && jacobian.rows() > 0);
  Impl& m = *impl_;
  m.n = jacobian.rows();
  m.data.jacobian = jacobian;
  SUNContext ctx = nullptr;
  check_flag(SUNContext_Create(nullptr, &ctx), "SUNContext_Create");
  m.context.reset(ctx);
  m.state.reset(check_handle(N_VNew_Serial(m.n, ctx), "N_VNew_Serial"));
  N_VConst(0.0, m.state.get());
  m.matrix.reset(check_handle(SUNDenseMatrix(m.n, m.n, ctx), "SUNDenseMatrix"));
  m.solver.reset(check_handle(SUNLinSol_Dense(m.state.get(), m.matrix.get(), ctx), "SUNLinSol_Dense"));
  // Adams-Moulton: the quarter car is not stiff at these tolerances.
  m.memory.reset(check_handle(CVodeCreate(CV_ADAMS, ctx), "CVodeCreate"));
  void* mem = m.memory.get();
  check_flag(CVodeInit(mem, rhs_callback, 0.0, m.state.get()), "CVodeInit");
  check_flag(CVodeSStolerances(mem, settings.rtol, settings.atol), "CVodeSStolerances");
  check_flag(CVodeSetUserData(mem, &m.data), "CVodeSetUserData");
  check_flag(CVodeSetLinearSolver(mem, m.solver.get(), m.matrix.get()), "CVodeSetLinearSolver");
  check_flag(CVodeSetJacFn(mem, jacobian_callback), "CVodeSetJacFn");
  check_flag(CVodeSetMaxNumSteps(mem, settings.max_internal_steps), "CVodeSetMaxNumSteps");
  check_flag(CVodeSetErrHandlerFn(mem, keep_message, &m.last_message), "CVodeSetErrHandlerFn");
}

CvodeIntegrator::~CvodeIntegrator() = default;

void CvodeIntegrator::integrate(const OdeRightHandSide& rhs, double t0, double t1, double* x) {
  Impl& m = *impl_;
  QCAR_DEMAND(m.use != Impl::Use::kTrajectory);
  m.use = Impl::Use::kIntervals;
  void* mem = m.memory.get();
  m.data.rhs = &rhs;
  realtype* y = N_VGetArrayPointer(m.state.get());
  std::copy(x, x + m.n, y);
  check_flag(CVodeReInit(mem, t0, m.state.get()), "CVodeReInit");
  check_flag(CVodeSetStopTime(mem, t1), "CVodeSetStopTime");
  if (m.initial_step > 0) check_flag(CVodeSetInitStep(mem, m.initial_step), "CVodeSetInitStep");
  m.solve_to(t0, t1);
  std::copy(y, y + m.n, x);
  // The counters restart at every CVodeReInit.
  long steps = 0, rhs_evals = 0;
  check_flag(CVodeGetNumSteps(mem, &steps), "CVodeGetNumSteps");
  check_flag(CVodeGetNumRhsEvals(mem, &rhs_evals), "CVodeGetNumRhsEvals");
  if (m.initial_step == 0) check_flag(CVodeGetActualInitStep(mem, &m.initial_step), "CVodeGetActualInitStep");
  ++m.statistics.intervals;
  m.statistics.steps += steps;
  m.statistics.rhs_evals += rhs_evals;
}

void CvodeIntegrator::start(const OdeRightHandSide& rhs, double t0, const double* x0, double max_step) {
  Impl& m = *impl_;
  QCAR_DEMAND(m.use == Impl::Use::kUnused);
  m.use = Impl::Use::kTrajectory;
  m.data.rhs = &rhs;
  std::copy(x0, x0 + m.n, N_VGetArrayPointer(m.state.get()));
  check_flag(CVodeReInit(m.memory.get(), t0, m.state.get()), "CVodeReInit");
  check_flag(CVodeSetMaxStep(m.memory.get(), max_step), "CVodeSetMaxStep");
  m.trajectory_time = t0;
}

void CvodeIntegrator::advance_to(double t1, double* x) {
  Impl& m = *impl_;
  QCAR_DEMAND(m.use == Impl::Use::kTrajectory && t1 > m.trajectory_time);
  void* mem = m.memory.get();
  // Without a stop time CVODE may step past t1 and interpolates back, so
  // the right-hand side must be defined beyond t1.
  m.solve_to(m.trajectory_time, t1);
  const realtype* y = N_VGetArrayPointer(m.state.get());
  std::copy(y, y + m.n, x);
  m.trajectory_time = t1;
  // One trajectory: CVODE's counters are its totals.
  long steps = 0, rhs_evals = 0;
  check_flag(CVodeGetNumSteps(mem, &steps), "CVodeGetNumSteps");
  check_flag(CVodeGetNumRhsEvals(mem, &rhs_evals), "CVodeGetNumRhsEvals");
  ++m.statistics.intervals;
  m.statistics.steps = steps;
  m.statistics.rhs_evals = rhs_evals;
}

const CvodeStatistics& CvodeIntegrator::statistics() const { return impl_->statistics; }

}  // namespace qcar
