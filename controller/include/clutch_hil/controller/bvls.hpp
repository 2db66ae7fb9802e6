// Bounded-variable least squares: minimise || A x - b ||^2 subject to lo <= x <= hi, by
// the active-set method of Stark & Parker (1995) (Lawson & Hanson, ch. 23, for the
// non-negative case). Used by the adapter for the step of (3.16)/(3.26): A = J (with
// damping rows), b = -e, bounds from the physical bounds of K1, K2, F0, L2.
//
// Written here because no QP or bounded least-squares solver is packaged for this build
// (no OSQP, qpOASES, eiquadprog; Eigen 3.4 has no NNLS); it is checked against
// scipy.optimize.lsq_linear(method='bvls') on random problems (tests/controller).
#pragma once
#include <Eigen/Dense>

namespace clutch_hil::controller {

enum class BvlsStatus { kOptimal, kIterationLimit, kBadInput };

struct BvlsResult {
  Eigen::VectorXd x;
  BvlsStatus status = BvlsStatus::kBadInput;
  int iterations = 0;
  // -1 at the lower bound, +1 at the upper bound, 0 free (strictly inside)
  Eigen::VectorXi active;
};

// lo <= hi elementwise (equal bounds fix a variable); infinite bounds are allowed.
BvlsResult bvls(const Eigen::MatrixXd& a, const Eigen::VectorXd& b, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi,
                int max_iterations = 0 /* 0: 10 (n + 1) */);

}  // namespace clutch_hil::controller
