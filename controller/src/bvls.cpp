#include "clutch_hil/controller/bvls.hpp"

#include <cmath>
#include <limits>
#include <vector>

namespace clutch_hil::controller {
namespace {

enum State : int { kFree = 0, kLower = -1, kUpper = 1 };

// Least squares on the free columns, min-norm when they are rank deficient (an
// under-determined Jacobian step, 2 equations and 3 unknowns, without damping).
Eigen::VectorXd solve_free(const Eigen::MatrixXd& a, const Eigen::VectorXd& r, const std::vector<int>& free) {
  Eigen::MatrixXd af(a.rows(), static_cast<Eigen::Index>(free.size()));
  for (size_t k = 0; k < free.size(); ++k) af.col(static_cast<Eigen::Index>(k)) = a.col(free[k]);
  Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod(af);
  return cod.solve(r);
}

}  // namespace

BvlsResult bvls(const Eigen::MatrixXd& a, const Eigen::VectorXd& b, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi,
                int max_iterations) {
  BvlsResult res;
  const Eigen::Index n = a.cols();
  if (b.size() != a.rows() || lo.size() != n || hi.size() != n || n == 0) return res;
  for (Eigen::Index i = 0; i < n; ++i)
    if (!(lo[i] <= hi[i]) || std::isnan(lo[i]) || std::isnan(hi[i])) return res;
  if (!a.allFinite() || !b.allFinite()) return res;
  if (max_iterations <= 0) max_iterations = 10 * static_cast<int>(n + 1);

  // Start with every variable at a bound (the finite one nearest zero), as Stark &
  // Parker's "all bound" start.
  Eigen::VectorXd x(n);
  std::vector<int> state(static_cast<size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    if (std::isfinite(lo[i]) && (std::abs(lo[i]) <= std::abs(hi[i]) || !std::isfinite(hi[i]))) {
      x[i] = lo[i];
      state[static_cast<size_t>(i)] = kLower;
    } else if (std::isfinite(hi[i])) {
      x[i] = hi[i];
      state[static_cast<size_t>(i)] = kUpper;
    } else {
      x[i] = 0;
      state[static_cast<size_t>(i)] = kFree;
    }
  }
  const double scale = std::max(1.0, a.cwiseAbs().maxCoeff()) * std::max(1.0, b.cwiseAbs().maxCoeff());
  const double tol = 1e-12 * scale * static_cast<double>(a.rows() + n);
  int last_freed = -1;

  for (int it = 0; it < max_iterations; ++it) {
    res.iterations = it + 1;
    // Inner loop: solve on the free set; step back to the bounds when it leaves the box.
    for (int inner = 0; inner <= n; ++inner) {
      std::vector<int> free;
      Eigen::VectorXd r = b;
      for (Eigen::Index i = 0; i < n; ++i) {
        if (state[static_cast<size_t>(i)] == kFree) free.push_back(static_cast<int>(i));
        else r -= a.col(i) * x[i];
      }
      if (free.empty()) break;
      const Eigen::VectorXd z = solve_free(a, r, free);
      double alpha = 1.0;
      int hit = -1;
      for (size_t k = 0; k < free.size(); ++k) {
        const int i = free[k];
        const double zi = z[static_cast<Eigen::Index>(k)];
        if (zi < lo[i] || zi > hi[i]) {
          const double bound = zi < lo[i] ? lo[i] : hi[i];
          const double denom = zi - x[i];
          const double t = denom == 0 ? 0.0 : (bound - x[i]) / denom;
          if (t < alpha) {
            alpha = std::max(0.0, t);
            hit = i;
          }
        }
      }
      for (size_t k = 0; k < free.size(); ++k) {
        const int i = free[k];
        x[i] += alpha * (z[static_cast<Eigen::Index>(k)] - x[i]);
      }
      if (hit < 0) break;  // the free solution is inside the box
      // Variables that reached a bound leave the free set.
      for (int i : free) {
        if (x[i] <= lo[i] + 1e-14 * std::max(1.0, std::abs(lo[i]))) {
          x[i] = lo[i];
          state[static_cast<size_t>(i)] = kLower;
        } else if (x[i] >= hi[i] - 1e-14 * std::max(1.0, std::abs(hi[i]))) {
          x[i] = hi[i];
          state[static_cast<size_t>(i)] = kUpper;
        }
      }
      if (state[static_cast<size_t>(hit)] == kFree) state[static_cast<size_t>(hit)] = x[hit] <= 0.5 * (lo[hit] + hi[hit]) ? kLower : kUpper;
    }
    // KKT check: the negative gradient w = A^T (b - A x) must point out of the box at
    // every bound variable.
    const Eigen::VectorXd w = a.transpose() * (b - a * x);
    int best = -1;
    double best_w = tol;
    for (Eigen::Index i = 0; i < n; ++i) {
      const int s = state[static_cast<size_t>(i)];
      const double v = s == kLower ? w[i] : s == kUpper ? -w[i] : 0.0;
      if (lo[i] == hi[i]) continue;  // fixed variable
      if (v > best_w && static_cast<int>(i) != last_freed) {
        best_w = v;
        best = static_cast<int>(i);
      }
    }
    if (best < 0) {
      // Optimal, unless the only violator was the variable just freed and bounced back;
      // then look again allowing it (it is optimal when its multiplier is within tol).
      bool optimal = true;
      if (last_freed >= 0) {
        const int s = state[static_cast<size_t>(last_freed)];
        const double v = s == kLower ? w[last_freed] : s == kUpper ? -w[last_freed] : 0.0;
        if (v > tol) {
          best = last_freed;
          optimal = false;
        }
      }
      if (optimal) {
        res.status = BvlsStatus::kOptimal;
        break;
      }
    }
    state[static_cast<size_t>(best)] = kFree;
    last_freed = best;
    res.status = BvlsStatus::kIterationLimit;
  }
  res.x = x;
  res.active.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const int s = state[static_cast<size_t>(i)];
    res.active[i] = (s == kFree && x[i] <= lo[i]) ? -1 : (s == kFree && x[i] >= hi[i]) ? 1 : s;
  }
  return res;
}

}  // namespace clutch_hil::controller
