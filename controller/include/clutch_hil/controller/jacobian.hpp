// Learning the Jacobian J = d e / d theta0 of the shift errors e = (e_t23, e_t34) with
// respect to theta0 = (K1, K2, F0, L2), row by row (thesis section 3.3.1). Three learners,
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

// theta0's size: the thesis's K1, K2, F0 and, beyond it, the Region-2 stroke length
// (adapter.hpp).
inline constexpr int kTheta0Size = 4;
using Theta0 = Eigen::Matrix<double, kTheta0Size, 1>;
using Theta0Jacobian = Eigen::Matrix<double, 2, kTheta0Size>;
using Theta0Covariance = Eigen::Matrix<double, kTheta0Size, kTheta0Size>;

enum class JacobianMethod { kKalman, kRls, kLms };
// "kalman", "rls", "lms": the names in configs, on command lines and in the LCM records.
const char* to_string(JacobianMethod m);
std::optional<JacobianMethod> jacobian_method_named(std::string_view name);

struct JacobianParams {
  JacobianMethod method = JacobianMethod::kKalman;
  Theta0 q_drift = Theta0::Constant(1e-3);  // Kalman Q_j (diagonal), in normalised units
  double r_noise = 1e-2;          // Kalman R_j
  double lambda = 0.95;           // RLS forgetting factor
  double alpha = 0.5;             // LMS learning rate, 0 < alpha < 2
  double p0 = 1.0;                // initial covariance (diagonal), normalised units
  double min_step = 1e-9;         // |du| below this: no information, no update
};

struct JacobianState {
  Theta0Jacobian j = Theta0Jacobian::Zero();
  Theta0Covariance p[2] = {Theta0Covariance::Identity(), Theta0Covariance::Identity()};
  int updates = 0;
};

JacobianState init_jacobian(const Theta0Jacobian& j0, const JacobianParams& p);
// One update with the parameter step du and the error change de it produced.
JacobianState update_jacobian(const JacobianState& s, const Theta0& du, const Eigen::Vector2d& de,
                              const JacobianParams& p);

}  // namespace clutch_hil::controller
