// The Jacobian learners of section 3.3.1 on a known linear map: each converges to the true
// J under persistent excitation; printed side by side so their speed can be compared as
// the thesis discusses (Kalman vs RLS with forgetting vs LMS).
#include "clutch_hil/controller/jacobian.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <random>

using namespace clutch_hil::controller;

namespace {
Theta0Jacobian true_j() {
  Theta0Jacobian j;
  j << -0.8, -0.5, 0.3, 0.7, -0.2, -0.9, 0.6, 0.65;
  return j;
}

// Updates until the estimate is within 2 % (Frobenius) of the truth; -1 if never.
int updates_to_converge(JacobianMethod m, double noise, unsigned seed, double* final_err) {
  JacobianParams p;
  p.method = m;
  JacobianState s = init_jacobian(Theta0Jacobian::Zero(), p);
  std::mt19937 rng(seed);
  std::normal_distribution<double> step(0.0, 0.1), meas(0.0, noise);
  int converged = -1;
  for (int n = 1; n <= 300; ++n) {
    const Theta0 du(step(rng), step(rng), step(rng), step(rng));
    const Eigen::Vector2d de = true_j() * du + Eigen::Vector2d(meas(rng), meas(rng));
    s = update_jacobian(s, du, de, p);
    const double err = (s.j - true_j()).norm() / true_j().norm();
    if (converged < 0 && err < 0.02) converged = n;
    *final_err = err;
  }
  return converged;
}
}  // namespace

TEST(Jacobian, EveryLearnerConvergesWithoutNoise) {
  for (auto m : {JacobianMethod::kKalman, JacobianMethod::kRls, JacobianMethod::kLms}) {
    double err = 0;
    const int n = updates_to_converge(m, 0.0, 1, &err);
    std::printf("method %d: within 2 %% after %d updates, final error %.2e\n", static_cast<int>(m), n, err);
    EXPECT_GT(n, 0);
    EXPECT_LT(err, 1e-3);
  }
}

TEST(Jacobian, KalmanToleratesMeasurementNoise) {
  double err_k = 0, err_l = 0;
  updates_to_converge(JacobianMethod::kKalman, 0.002, 2, &err_k);
  updates_to_converge(JacobianMethod::kLms, 0.002, 2, &err_l);
  std::printf("with noise: Kalman final error %.3f, LMS %.3f\n", err_k, err_l);
  EXPECT_LT(err_k, 0.1);
}

TEST(Jacobian, NoStepNoUpdate) {
  JacobianParams p;
  JacobianState s = init_jacobian(true_j(), p);
  const JacobianState n = update_jacobian(s, Theta0::Zero(), Eigen::Vector2d(1, 1), p);
  EXPECT_EQ(n.updates, 0);
  EXPECT_TRUE(n.j.isApprox(true_j()));
}

TEST(Jacobian, KalmanCovarianceDriftsUpWithoutExcitationAlongADirection) {
  JacobianParams p;
  JacobianState s = init_jacobian(true_j(), p);
  // Excite only the first parameter: the covariance of the others grows by Q each time.
  for (int i = 0; i < 50; ++i) s = update_jacobian(s, Theta0(0.1, 0, 0, 0), true_j() * Theta0(0.1, 0, 0, 0), p);
  EXPECT_LT(s.p[0](0, 0), 0.1);
  EXPECT_NEAR(s.p[0](1, 1), p.p0 + 50 * p.q_drift[1], 1e-9);  // linear growth (the thesis's point (i))
}
