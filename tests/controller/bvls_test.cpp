// BVLS optimality conditions on hand-made cases (scipy is the reference in
// test_bvls_scipy.py; these need no Python).
#include "clutch_hil/controller/bvls.hpp"

#include <gtest/gtest.h>

#include <limits>

using namespace clutch_hil::controller;

TEST(Bvls, UnconstrainedOptimumInsideTheBoxIsPlainLeastSquares) {
  Eigen::MatrixXd a(3, 2);
  a << 1, 0, 0, 1, 1, 1;
  Eigen::VectorXd b(3);
  b << 1, 2, 3;
  const auto r = bvls(a, b, Eigen::VectorXd::Constant(2, -10), Eigen::VectorXd::Constant(2, 10));
  ASSERT_EQ(r.status, BvlsStatus::kOptimal);
  EXPECT_NEAR(r.x[0], 1, 1e-12);
  EXPECT_NEAR(r.x[1], 2, 1e-12);
  EXPECT_EQ(r.active, Eigen::VectorXi::Zero(2));
}

TEST(Bvls, ClipsToTheBoundAndReoptimisesTheRest) {
  Eigen::MatrixXd a = Eigen::MatrixXd::Identity(2, 2);
  Eigen::VectorXd b(2);
  b << 5, -0.5;
  const auto r = bvls(a, b, Eigen::VectorXd::Constant(2, -1), Eigen::VectorXd::Constant(2, 1));
  ASSERT_EQ(r.status, BvlsStatus::kOptimal);
  EXPECT_DOUBLE_EQ(r.x[0], 1);
  EXPECT_NEAR(r.x[1], -0.5, 1e-12);
  EXPECT_EQ(r.active[0], 1);
  EXPECT_EQ(r.active[1], 0);
}

TEST(Bvls, UnderdeterminedJacobianStepHitsZeroError) {
  // The adapter's problem: 2 errors, 3 parameters; a step that zeroes e exists in the box.
  Eigen::MatrixXd j(2, 3);
  j << -0.8, -0.5, 0.3, -0.2, -0.9, 0.6;
  Eigen::VectorXd e(2);
  e << 0.05, -0.02;
  const auto r = bvls(j, -e, Eigen::VectorXd::Constant(3, -1), Eigen::VectorXd::Constant(3, 1));
  ASSERT_EQ(r.status, BvlsStatus::kOptimal);
  EXPECT_LT((j * r.x + e).norm(), 1e-12);
}

TEST(Bvls, BadInputIsReportedNotCrashed) {
  Eigen::MatrixXd a = Eigen::MatrixXd::Identity(2, 2);
  Eigen::VectorXd b(2);
  b << 1, 1;
  EXPECT_EQ(bvls(a, b, Eigen::VectorXd::Constant(2, 1), Eigen::VectorXd::Constant(2, 0)).status, BvlsStatus::kBadInput);
  EXPECT_EQ(bvls(a, Eigen::VectorXd::Constant(3, 1), Eigen::VectorXd::Zero(2), Eigen::VectorXd::Ones(2)).status,
            BvlsStatus::kBadInput);
  b[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(bvls(a, b, Eigen::VectorXd::Zero(2), Eigen::VectorXd::Ones(2)).status, BvlsStatus::kBadInput);
}
