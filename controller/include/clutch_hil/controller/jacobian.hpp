// Learning the Jacobian J = d e / d theta0 of the shift errors e = (e_t23, e_t34) with
// respect to theta0 = (K1, K2, F0), row by row (thesis section 3.3.1). Three learners,
// selectable, so that their convergence can be compared as the thesis discusses:
//   Kalman filter (3.18)-(3.19):  J_j += P du (de_j - J_j du) / (R + du' P du)
//                                 P   -= P du du' P / (R + du' P du) - Q
//   RLS with forgetting (3.23)-(3.24): the same gain with lambda in place of R, and
//                                 P = (P - ...) / lambda
//   LMS (3.20):                   J_j += alpha (de_j - J_j du) du' / (du' du)
// (The thesis's "j = 1,2,3" is a slip: J has two rows, one per error.) Pure functions of
// explicit state; nothing here reads a clock or a file.
#pragma once
#include <Eigen/Dense>
#include <optional>
#include <string_view>

namespace clutch_hil::controller {

enum class JacobianMethod { kKalman, kRls, kLms };
// "kalman", "rls", "lms": the names in configs, on command lines and in the LCM records.
const char* to_string(JacobianMethod m);
std::optional<JacobianMethod> jacobian_method_named(std::string_view name);

struct JacobianParams {
  JacobianMethod method = JacobianMethod::kKalman;
  Eigen::Vector3d q_drift = Eigen::Vector3d::Constant(1e-3);  // Kalman Q_j (diagonal), in normalised units
  double r_noise = 1e-2;          // Kalman R_j
  double lambda = 0.95;           // RLS forgetting factor
  double alpha = 0.5;             // LMS learning rate, 0 < alpha < 2
  double p0 = 1.0;                // initial covariance (diagonal), normalised units
  double min_step = 1e-9;         // |du| below this: no information, no update
};

struct JacobianState {
  Eigen::Matrix<double, 2, 3> j = Eigen::Matrix<double, 2, 3>::Zero();
  Eigen::Matrix3d p[2] = {Eigen::Matrix3d::Identity(), Eigen::Matrix3d::Identity()};
  int updates = 0;
};

JacobianState init_jacobian(const Eigen::Matrix<double, 2, 3>& j0, const JacobianParams& p);
// One update with the parameter step du and the error change de it produced.
JacobianState update_jacobian(const JacobianState& s, const Eigen::Vector3d& du, const Eigen::Vector2d& de,
                              const JacobianParams& p);

}  // namespace clutch_hil::controller
