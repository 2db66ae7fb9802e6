#include "clutch_hil/controller/adapter.hpp"

#include <cmath>

#include "clutch_hil/controller/bvls.hpp"

namespace clutch_hil::controller {

AdapterState initial_adapter_state(const ClutchModelParams& c) {
  AdapterState a;
  a.calibration = Eigen::Vector3d(c.k1_fill, c.k2_fill, c.f0_n);
  return a;
}

void apply_theta0(const AdapterState& a, ClutchModelParams& m) {
  m.k1_fill = a.calibration[0] * a.u[0];
  m.k2_fill = a.calibration[1] * a.u[1];
  m.f0_n = a.calibration[2] * a.u[2];
}

Eigen::Vector2d model_event_times(const std::vector<double>& cmd, double dt, double temp, const ClutchModelParams& m) {
  EstimatorState s = initial_estimator_state(m, 0);
  // A slow model may not reach the events within the history: the last command is then
  // held (up to 3 s more), so the times, and their gradients, stay informative.
  const size_t extra = static_cast<size_t>(3.0 / dt);
  for (size_t k = 0; k < cmd.size() + extra && !cmd.empty(); ++k) {
    s = estimator_step(s, cmd[std::min(k, cmd.size() - 1)], temp, dt, m);
    if (s.t34_s >= 0) break;
  }
  const double end = static_cast<double>(cmd.size() + extra) * dt;
  const double t23 = s.t23_s >= 0 ? s.t23_s - s.fill_start_s : end;
  const double t34 = s.t34_s >= 0 ? s.t34_s - s.fill_start_s : end;
  return {t23, t34};
}

Eigen::Matrix<double, 2, 3> finite_difference_jacobian(const std::vector<double>& cmd, double dt, double temp,
                                                       const AdapterState& a, const ClutchModelParams& m, double step) {
  Eigen::Matrix<double, 2, 3> j;
  for (int i = 0; i < 3; ++i) {
    // Central differences; a wider step where the model barely reacts (a flat region).
    for (double h = step; h <= 0.4; h *= 2) {
      AdapterState plus = a, minus = a;
      plus.u[i] += h;
      minus.u[i] = std::max(1e-3, minus.u[i] - h);
      ClutchModelParams mp = m, mm = m;
      apply_theta0(plus, mp);
      apply_theta0(minus, mm);
      j.col(i) = (model_event_times(cmd, dt, temp, mp) - model_event_times(cmd, dt, temp, mm)) / (plus.u[i] - minus.u[i]);
      if (j.col(i).norm() > 1e-4) break;
    }
  }
  return j;
}

AdapterParams noise_robust(AdapterParams p) {
  p.gain_decay = 3;
  p.stall_updates = 1 << 30;
  p.line_search = false;
  p.jacobian.r_noise = 1e6;  // the Kalman gain vanishes: J stays the finite-difference one
  return p;
}

AdapterState adapter_update(const AdapterState& a0, const ShiftEvidence& ev, ClutchModelParams& m, const AdapterParams& p) {
  AdapterState a = a0;
  a.pending.push_back(ev.e);
  if (static_cast<int>(a.pending.size()) < p.every_n_shifts) {
    apply_theta0(a, m);
    return a;
  }
  Eigen::Vector2d e = Eigen::Vector2d::Zero();
  for (const auto& v : a.pending) e += v;
  e /= static_cast<double>(a.pending.size());
  a.pending.clear();

  const double err = e.cwiseAbs().maxCoeff();
  if (!a.jacobian_ready) {
    a.jac = init_jacobian(finite_difference_jacobian(ev.cmd_pa, ev.dt_s, ev.oil_temp_c, a, m, p.fd_step), p.jacobian);
    a.jacobian_ready = true;
  } else if (a.has_prev) {
    a.jac = update_jacobian(a.jac, a.u - a.u_prev, e - a.e_prev, p.jacobian);
  }
  // Stalled: re-initialise the Jacobian in the new parameter space (section 3.3.3).
  if (err < a.best_error_s - 1e-4) {
    a.best_error_s = err;
    a.stalled = 0;
  } else if (++a.stalled >= p.stall_updates) {
    a.jac = init_jacobian(finite_difference_jacobian(ev.cmd_pa, ev.dt_s, ev.oil_temp_c, a, m, p.fd_step), p.jacobian);
    a.stalled = 0;
    a.best_error_s = err;
    ++a.resets;
    a.gain_origin = a.updates;
  }
  a.u_prev = a.u;
  a.e_prev = e;
  a.has_prev = true;
  // F0 from the inertia phase, once it can be trusted, then held (it applies from the
  // next shift on, after the Jacobian has been updated with the step actually taken).
  if (p.identify_f0 && ev.f0.ok) {
    const double u_f0 = std::clamp(ev.f0.f0_n / a.calibration[2], p.lo[2], p.hi[2]);
    // Average with what was identified before: each shift is one noisy estimate.
    a.f0_identified_u = a.f0_identified ? (1 - p.f0_weight) * a.f0_identified_u + p.f0_weight * u_f0 : u_f0;
    if (!a.f0_identified || p.f0_prior_s <= 0) a.u[2] = a.f0_identified_u;
    a.f0_identified = true;
  }

  if (err > p.converged_s) {
    // (3.16) with damping rows, within the bounds and the step limit; F0 held once
    // identified.
    const bool identified = p.identify_f0 && a.f0_identified;
    const bool prior = identified && p.f0_prior_s > 0;
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(prior ? 6 : 5, 3);
    A.topRows(2) = a.jac.j;
    A.middleRows(2, 3) = std::sqrt(p.damping) * Eigen::Matrix3d::Identity();
    Eigen::VectorXd b = Eigen::VectorXd::Zero(A.rows());
    b.head(2) = -e;
    // The identified F0 as a third measurement: a row weighing its relative error against
    // the timing errors (f0_prior_s seconds per unit).
    if (prior) {
      A(5, 2) = p.f0_prior_s;
      b[5] = -p.f0_prior_s * (a.u[2] - a.f0_identified_u);
    }
    Eigen::VectorXd lo(3), hi(3);
    for (int i = 0; i < 3; ++i) {
      lo[i] = std::max(p.lo[i] - a.u[i], -p.max_step);
      hi[i] = std::min(p.hi[i] - a.u[i], p.max_step);
    }
    if (identified && !prior) lo[2] = hi[2] = 0;
    const BvlsResult r = bvls(A, b, lo, hi);
    if (r.status == BvlsStatus::kOptimal) {
      // Safeguard beyond the thesis: the model is cheap, so the step is checked on it. The
      // detected times of this shift are t = t_model(u) - e; a step whose model times are
      // further from them than now is halved (a backtracking line search).
      Eigen::Vector3d step = r.x;
      if (p.line_search && !ev.cmd_pa.empty()) {
        ClutchModelParams mc = m;
        apply_theta0(a, mc);
        const Eigen::Vector2d t_meas = model_event_times(ev.cmd_pa, ev.dt_s, ev.oil_temp_c, mc) - e;
        for (int k = 0; k < 5; ++k) {
          AdapterState trial = a;
          trial.u += step;
          ClutchModelParams mt = m;
          apply_theta0(trial, mt);
          if ((model_event_times(ev.cmd_pa, ev.dt_s, ev.oil_temp_c, mt) - t_meas).norm() < e.norm()) break;
          step *= 0.5;
        }
      }
      if (p.gain_decay > 0) step *= p.gain_decay / (p.gain_decay + static_cast<double>(a.updates - a.gain_origin));
      a.u += step;
      a.active = r.active;
    }
  }
  ++a.updates;
  apply_theta0(a, m);
  return a;
}

}  // namespace clutch_hil::controller
