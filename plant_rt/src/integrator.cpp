#include "clutch_hil/plant/integrator.hpp"

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <cmath>

#include <fmt/format.h>

namespace clutch_hil::plant {

struct CvodeIntegrator::Impl {
  SUNContext ctx = nullptr;
  N_Vector y = nullptr;
  N_Vector abstol = nullptr;
  SUNMatrix a = nullptr;
  SUNLinearSolver ls = nullptr;
  void* mem = nullptr;
  int n_roots = 0;
  std::vector<int> roots_found;
  Rhs rhs;
  RootFn roots;
  long steps_before = 0, rhs_before = 0;  // CVodeReInit resets CVODE's counters
};

namespace {
void check(int flag, const char* what) {
  if (flag < 0) throw IntegratorError(fmt::format("CVODE {} failed with flag {}", what, flag));
}

}  // namespace

CvodeIntegrator::CvodeIntegrator(size_t n, int n_roots, Rhs rhs, RootFn roots, double rel_tol,
                                 const std::vector<double>& abs_tol, double max_step)
    : impl_(new Impl) {
  if (abs_tol.size() != n) throw std::invalid_argument("CvodeIntegrator: abs_tol size differs from the state size");
  Impl& s = *impl_;
  s.rhs = std::move(rhs);
  s.roots = std::move(roots);
  s.n_roots = n_roots;
  s.roots_found.assign(static_cast<size_t>(n_roots), 0);
  check(SUNContext_Create(nullptr, &s.ctx), "SUNContext_Create");
  s.y = N_VNew_Serial(static_cast<sunindextype>(n), s.ctx);
  s.abstol = N_VNew_Serial(static_cast<sunindextype>(n), s.ctx);
  N_VConst(0.0, s.y);
  for (size_t i = 0; i < n; ++i) N_VGetArrayPointer(s.abstol)[i] = abs_tol[i];
  s.mem = CVodeCreate(CV_BDF, s.ctx);
  if (!s.mem) throw IntegratorError("CVodeCreate failed");
  check(CVodeInit(s.mem,
                  [](sunrealtype t, N_Vector y, N_Vector ydot, void* user) -> int {
                    static_cast<Impl*>(user)->rhs(t, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot));
                    return 0;
                  },
                  0.0, s.y),
        "CVodeInit");
  check(CVodeSVtolerances(s.mem, rel_tol, s.abstol), "CVodeSVtolerances");
  s.a = SUNDenseMatrix(static_cast<sunindextype>(n), static_cast<sunindextype>(n), s.ctx);
  s.ls = SUNLinSol_Dense(s.y, s.a, s.ctx);
  check(CVodeSetLinearSolver(s.mem, s.ls, s.a), "CVodeSetLinearSolver");
  check(CVodeSetUserData(s.mem, impl_), "CVodeSetUserData");
  check(CVodeSetMaxStep(s.mem, max_step), "CVodeSetMaxStep");
  check(CVodeSetMaxNumSteps(s.mem, 100000), "CVodeSetMaxNumSteps");
  // Initial step: the hydraulics are stiff right after a reset or a mode switch.
  check(CVodeSetInitStep(s.mem, 1e-7), "CVodeSetInitStep");
  if (n_roots > 0) {
    check(CVodeRootInit(s.mem, n_roots,
                        [](sunrealtype t, N_Vector y, sunrealtype* g, void* user) -> int {
                          static_cast<Impl*>(user)->roots(t, N_VGetArrayPointer(y), g);
                          return 0;
                        }),
          "CVodeRootInit");
    // A root function that is zero where the integration restarts is expected here (a
    // clutch breaking away starts from zero slip): CVODE masks it; no warning needed.
    check(CVodeSetNoInactiveRootWarn(s.mem), "CVodeSetNoInactiveRootWarn");
  }
}

CvodeIntegrator::~CvodeIntegrator() {
  Impl& s = *impl_;
  if (s.mem) CVodeFree(&s.mem);
  if (s.ls) SUNLinSolFree(s.ls);
  if (s.a) SUNMatDestroy(s.a);
  if (s.y) N_VDestroy(s.y);
  if (s.abstol) N_VDestroy(s.abstol);
  if (s.ctx) SUNContext_Free(&s.ctx);
  delete impl_;
}

void CvodeIntegrator::reinit(double t, const double* y) {
  Impl& s = *impl_;
  double* dst = N_VGetArrayPointer(s.y);
  const sunindextype n = N_VGetLength(s.y);
  for (sunindextype i = 0; i < n; ++i) dst[i] = y[i];
  long v = 0;
  if (CVodeGetNumSteps(s.mem, &v) == CV_SUCCESS) s.steps_before += v;
  if (CVodeGetNumRhsEvals(s.mem, &v) == CV_SUCCESS) s.rhs_before += v;
  check(CVodeReInit(s.mem, t, s.y), "CVodeReInit");
  t_ = t;
  ++reinits_;
}

const double* CvodeIntegrator::y() const { return N_VGetArrayPointer(impl_->y); }
double* CvodeIntegrator::y_mutable() { return N_VGetArrayPointer(impl_->y); }

void CvodeIntegrator::advance(double t_stop, const OnRoot& on_root) {
  Impl& s = *impl_;
  int guard = 0;
  while (t_ < t_stop) {
    check(CVodeSetStopTime(s.mem, t_stop), "CVodeSetStopTime");
    double t_reached = t_;
    const int flag = CVode(s.mem, t_stop, s.y, &t_reached, CV_NORMAL);
    if (flag < 0) throw IntegratorError(fmt::format("CVODE failed at t = {:.6f} s with flag {} ({})", t_, flag, CVodeGetReturnFlagName(flag)));
    t_ = t_reached;
    if (flag == CV_ROOT_RETURN) {
      ++root_returns_;
      check(CVodeGetRootInfo(s.mem, s.roots_found.data()), "CVodeGetRootInfo");
      on_root(t_, N_VGetArrayPointer(s.y), s.roots_found.data());
      reinit(t_, N_VGetArrayPointer(s.y));
      // A mode switch that immediately re-triggers itself would loop forever: physics
      // bounds the number of switches per tick, so many of them is a modelling error.
      if (++guard > 200) throw IntegratorError(fmt::format("more than 200 mode switches in one step at t = {:.6f} s", t_));
    } else if (std::abs(t_ - t_stop) < 1e-12 * std::max(1.0, std::abs(t_stop))) {
      t_ = t_stop;
    }
  }
}

IntegratorStats CvodeIntegrator::stats() const {
  IntegratorStats st;
  long v = 0;
  CVodeGetNumSteps(impl_->mem, &v);
  st.steps = impl_->steps_before + v;
  CVodeGetNumRhsEvals(impl_->mem, &v);
  st.rhs_evals = impl_->rhs_before + v;
  st.root_returns = root_returns_;
  st.reinits = reinits_;
  return st;
}

}  // namespace clutch_hil::plant
