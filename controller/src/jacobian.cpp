#include "clutch_hil/controller/jacobian.hpp"

namespace clutch_hil::controller {

const char* to_string(JacobianMethod m) {
  return m == JacobianMethod::kRls ? "rls" : m == JacobianMethod::kLms ? "lms" : "kalman";
}

std::optional<JacobianMethod> jacobian_method_named(std::string_view name) {
  for (auto m : {JacobianMethod::kKalman, JacobianMethod::kRls, JacobianMethod::kLms})
    if (name == to_string(m)) return m;
  return std::nullopt;
}

JacobianState init_jacobian(const Theta0Jacobian& j0, const JacobianParams& p) {
  JacobianState s;
  s.j = j0;
  for (auto& m : s.p) m = Theta0Covariance::Identity() * p.p0;
  return s;
}

JacobianState update_jacobian(const JacobianState& s, const Theta0& du, const Eigen::Vector2d& de,
                              const JacobianParams& p) {
  JacobianState n = s;
  if (du.norm() < p.min_step) return n;
  for (int row = 0; row < 2; ++row) {
    const Eigen::Matrix<double, 1, kTheta0Size> jr = s.j.row(row);
    const double innovation = de[row] - jr.dot(du);
    const Theta0Covariance& pm = s.p[row];
    switch (p.method) {
      case JacobianMethod::kKalman: {
        const Theta0 pdu = pm * du;
        const double denom = p.r_noise + du.dot(pdu);
        n.j.row(row) = jr + (pdu * (innovation / denom)).transpose();
        n.p[row] = pm - pdu * pdu.transpose() / denom + Theta0Covariance(p.q_drift.asDiagonal());
        break;
      }
      case JacobianMethod::kRls: {
        const Theta0 pdu = pm * du;
        const double denom = p.lambda + du.dot(pdu);
        n.j.row(row) = jr + (pdu * (innovation / denom)).transpose();
        n.p[row] = (pm - pdu * pdu.transpose() / denom) / p.lambda;
        break;
      }
      case JacobianMethod::kLms:
        n.j.row(row) = jr + (p.alpha * innovation / du.squaredNorm()) * du.transpose();
        break;
    }
    n.p[row] = 0.5 * (n.p[row] + n.p[row].transpose());  // keep it symmetric against round-off
  }
  ++n.updates;
  return n;
}

}  // namespace clutch_hil::controller
