// SUNDIALS CVODE (BDF, dense direct linear solver) behind a small interface: advance to a
// stop time, handing every root found to the caller, who may change the state (a mode
// switch), after which the integrator re-initialises at that point. The stop time is
// set again for each advance (in CVODE 6.4 it is one-shot); root functions survive
// CVodeReInit, so they are registered once.
#pragma once
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <vector>

namespace clutch_hil::plant {

struct IntegratorStats {
  long steps = 0;
  long rhs_evals = 0;
  long root_returns = 0;
  long reinits = 0;
};

class IntegratorError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class CvodeIntegrator {
 public:
  using Rhs = std::function<void(double t, const double* y, double* ydot)>;
  using RootFn = std::function<void(double t, const double* y, double* g)>;
  // on_root(t, y, rootsfound): may modify y; the integrator re-initialises afterwards.
  using OnRoot = std::function<void(double t, double* y, const int* rootsfound)>;

  CvodeIntegrator(size_t n, int n_roots, Rhs rhs, RootFn roots, double rel_tol, const std::vector<double>& abs_tol,
                  double max_step);
  ~CvodeIntegrator();
  CvodeIntegrator(const CvodeIntegrator&) = delete;
  CvodeIntegrator& operator=(const CvodeIntegrator&) = delete;

  void reinit(double t, const double* y);
  // Integrates to t_stop exactly (throws IntegratorError if CVODE fails).
  void advance(double t_stop, const OnRoot& on_root);
  double t() const { return t_; }
  const double* y() const;
  double* y_mutable();
  IntegratorStats stats() const;

 private:
  struct Impl;
  Impl* impl_;
  double t_ = 0;
  long reinits_ = 0, root_returns_ = 0;
};

}  // namespace clutch_hil::plant
