#include "clutch_hil/controller/adapter.hpp"

#include <algorithm>
#include <cmath>

#include "clutch_hil/controller/bvls.hpp"

namespace clutch_hil::controller {

AdapterState initial_adapter_state(const ClutchModelParams& c) {
  AdapterState a;
  a.calibration = Theta0(c.k1_fill, c.k2_fill, c.f0_n, region2_stroke_m(c));
  return a;
}

void apply_theta0(const AdapterState& a, ClutchModelParams& m) {
  m.k1_fill = a.calibration[0] * a.u[0];
  m.k2_fill = a.calibration[1] * a.u[1];
  m.f0_n = a.calibration[2] * a.u[2];
  m.x_max_m = m.x_free_m + a.calibration[3] * a.u[3];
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

Theta0Jacobian finite_difference_jacobian(const std::vector<double>& cmd, double dt, double temp, const AdapterState& a,
                                          const ClutchModelParams& m, double step, bool with_stroke) {
  Theta0Jacobian j = Theta0Jacobian::Zero();
  for (int i = 0; i < (with_stroke ? kTheta0Size : 3); ++i) {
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

namespace {
// Mean over the window of (model times at `m` - detected times), s.
Eigen::Vector2d window_error(const std::vector<WindowShift>& w, const ClutchModelParams& m) {
  Eigen::Vector2d e = Eigen::Vector2d::Zero();
  for (const auto& s : w) e += model_event_times(s.cmd_pa, s.dt_s, s.oil_temp_c, m) - s.t_detected_s;
  return w.empty() ? e : Eigen::Vector2d(e / static_cast<double>(w.size()));
}

ClutchModelParams with_theta0(const AdapterState& a, const ClutchModelParams& m) {
  ClutchModelParams out = m;
  apply_theta0(a, out);
  return out;
}

// The window's shifts grouped by oil temperature: sorted, a new group where a shift is more
// than `width_c` warmer than its group's coldest. One group when width_c <= 0.
std::vector<std::vector<size_t>> temperature_groups(const std::vector<WindowShift>& w, double width_c) {
  std::vector<size_t> order(w.size());
  for (size_t i = 0; i < w.size(); ++i) order[i] = i;
  if (width_c <= 0) return {order};
  std::stable_sort(order.begin(), order.end(), [&](size_t i, size_t j) { return w[i].oil_temp_c < w[j].oil_temp_c; });
  std::vector<std::vector<size_t>> groups;
  for (size_t i : order) {
    if (groups.empty() || w[i].oil_temp_c - w[groups.back().front()].oil_temp_c > width_c) groups.emplace_back();
    groups.back().push_back(i);
  }
  return groups;
}

// A temperature group's rows of the stacked step: its mean error at `m` and the mean of its
// shifts' finite-difference Jacobians, both scaled by sqrt(its share of the window), so
// that the stacked squared norm is the share-weighted sum of the groups' squared errors.
struct GroupRows {
  Theta0Jacobian j;
  Eigen::Vector2d e;
};
GroupRows group_rows(const std::vector<WindowShift>& w, const std::vector<size_t>& g, const AdapterState& a,
                     const ClutchModelParams& m, double fd_step, bool with_stroke) {
  GroupRows r{Theta0Jacobian::Zero(), Eigen::Vector2d::Zero()};
  const ClutchModelParams mt = with_theta0(a, m);
  for (size_t i : g) {
    r.e += model_event_times(w[i].cmd_pa, w[i].dt_s, w[i].oil_temp_c, mt) - w[i].t_detected_s;
    r.j += finite_difference_jacobian(w[i].cmd_pa, w[i].dt_s, w[i].oil_temp_c, a, m, fd_step, with_stroke);
  }
  const double n = static_cast<double>(g.size());
  const double weight = std::sqrt(n / static_cast<double>(w.size()));
  r.e *= weight / n;
  r.j *= weight / n;
  return r;
}

// The share-weighted sum of the groups' squared mean errors at `m` (the stacked objective).
double grouped_cost(const std::vector<WindowShift>& w, const std::vector<std::vector<size_t>>& groups,
                    const ClutchModelParams& m) {
  double c = 0;
  for (const auto& g : groups) {
    Eigen::Vector2d e = Eigen::Vector2d::Zero();
    for (size_t i : g) e += model_event_times(w[i].cmd_pa, w[i].dt_s, w[i].oil_temp_c, m) - w[i].t_detected_s;
    const double n = static_cast<double>(g.size());
    c += (e / n).squaredNorm() * n / static_cast<double>(w.size());
  }
  return c;
}
// log(K_i / K_ref,i): what the K prior's row i weighs.
double log_k_over_ref(const AdapterState& a, const AdapterParams& p, int i) {
  const double ref = p.k_ref[i] > 0 ? p.k_ref[i] : a.calibration[i];
  return std::log(a.u[i] * a.calibration[i] / ref);
}
}  // namespace

AdapterState adapter_update(const AdapterState& a0, const ShiftEvidence& ev, ClutchModelParams& m, const AdapterParams& p) {
  AdapterState a = a0;
  const bool windowed = p.window_shifts > 1 && !ev.cmd_pa.empty();
  if (windowed) {
    // The detected times themselves, so that the error can be re-evaluated at any theta0:
    // the model replayed on the commands is the estimator that ran in the loop.
    const Eigen::Vector2d t_model = model_event_times(ev.cmd_pa, ev.dt_s, ev.oil_temp_c, with_theta0(a, m));
    a.window.push_back({ev.cmd_pa, t_model - ev.e, ev.dt_s, ev.oil_temp_c});
    // while, not if: a window restored from the store may be longer than this config's.
    while (a.window.size() > static_cast<size_t>(p.window_shifts)) a.window.erase(a.window.begin());
  }
  a.pending.push_back(ev.e);
  if (static_cast<int>(a.pending.size()) < p.every_n_shifts) {
    apply_theta0(a, m);
    return a;
  }
  // The error to fit: the window's, re-evaluated now, or the mean of the n shifts'.
  Eigen::Vector2d e = Eigen::Vector2d::Zero();
  if (windowed) {
    e = window_error(a.window, with_theta0(a, m));
  } else {
    for (const auto& v : a.pending) e += v;
    e /= static_cast<double>(a.pending.size());
  }
  a.pending.clear();

  const double err = e.cwiseAbs().maxCoeff();
  if (!a.jacobian_ready) {
    a.jac = init_jacobian(finite_difference_jacobian(ev.cmd_pa, ev.dt_s, ev.oil_temp_c, a, m, p.fd_step, p.adapt_stroke),
                          p.jacobian);
    a.jacobian_ready = true;
  } else if (a.has_prev) {
    a.jac = update_jacobian(a.jac, a.u - a.u_prev, e - a.e_prev, p.jacobian);
  }
  // Stalled: re-initialise the Jacobian in the new parameter space (section 3.3.3).
  if (err < a.best_error_s - 1e-4) {
    a.best_error_s = err;
    a.stalled = 0;
  } else if (++a.stalled >= p.stall_updates) {
    a.jac = init_jacobian(finite_difference_jacobian(ev.cmd_pa, ev.dt_s, ev.oil_temp_c, a, m, p.fd_step, p.adapt_stroke),
                          p.jacobian);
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

  // The window's errors at the theta0 the step starts from (F0 may just have moved).
  if (windowed && a.u[2] != a.u_prev[2]) e = window_error(a.window, with_theta0(a, m));
  // With the K prior there is something to do while the times fit: move along the
  // direction they leave open, toward the reference.
  const bool k_prior = p.k_prior_s > 0;
  if (err > p.converged_s || k_prior) {
    // (3.16) with damping rows, within the bounds and the step limit; F0 held once
    // identified.
    const bool identified = p.identify_f0 && a.f0_identified;
    const bool prior = identified && p.f0_prior_s > 0;
    // The timing rows: the window's mean error with the learned Jacobian, or, with shifts at
    // more than one oil temperature, each group's with its own.
    const auto groups = windowed ? temperature_groups(a.window, p.temperature_group_c) : std::vector<std::vector<size_t>>{};
    const bool grouped = groups.size() >= 2;
    const Eigen::Index timing = grouped ? static_cast<Eigen::Index>(2 * groups.size()) : 2;
    constexpr Eigen::Index n = kTheta0Size;
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(timing + n + (prior ? 1 : 0) + (k_prior ? 2 : 0), n);
    Eigen::VectorXd b = Eigen::VectorXd::Zero(A.rows());
    if (grouped) {
      for (size_t k = 0; k < groups.size(); ++k) {
        const GroupRows g = group_rows(a.window, groups[k], a, m, p.fd_step, p.adapt_stroke);
        A.middleRows(static_cast<Eigen::Index>(2 * k), 2) = g.j;
        b.segment(static_cast<Eigen::Index>(2 * k), 2) = -g.e;
      }
    } else {
      A.topRows(2) = a.jac.j;
      b.head(2) = -e;
    }
    A.middleRows(timing, n) = std::sqrt(p.damping) * Eigen::MatrixXd::Identity(n, n);
    // k_prior_w * log(K (u + du) / K_ref), linearised in du.
    auto set_k_prior_rows = [&](double w) {
      const Eigen::Index r0 = A.rows() - 2;
      for (int i = 0; i < 2; ++i) {
        A(r0 + i, i) = w / a.u[i];
        b[r0 + i] = -w * log_k_over_ref(a, p, i);
      }
    };
    double k_prior_w = k_prior ? p.k_prior_s : 0;
    if (k_prior) set_k_prior_rows(k_prior_w);
    // The identified F0 as a third measurement: a row weighing its relative error against
    // the timing errors (f0_prior_s seconds per unit).
    if (prior) {
      A(timing + n, 2) = p.f0_prior_s;
      b[timing + n] = -p.f0_prior_s * (a.u[2] - a.f0_identified_u);
    }
    Eigen::VectorXd lo(n), hi(n);
    for (int i = 0; i < n; ++i) {
      lo[i] = std::max(p.lo[i] - a.u[i], -p.max_step);
      hi[i] = std::min(p.hi[i] - a.u[i], p.max_step);
    }
    if (identified && !prior) lo[2] = hi[2] = 0;
    if (!p.adapt_stroke) lo[3] = hi[3] = 0;
    // The timing errors' squared norm at theta0 s, on the model: the window's (by group), or
    // this shift's (its detected times are t_model(u) - e).
    const Eigen::Vector2d t_meas =
        windowed || ev.cmd_pa.empty()
            ? Eigen::Vector2d::Zero()
            : Eigen::Vector2d(model_event_times(ev.cmd_pa, ev.dt_s, ev.oil_temp_c, with_theta0(a, m)) - e);
    auto timing_cost = [&](const AdapterState& s) {
      const ClutchModelParams ms = with_theta0(s, m);
      if (grouped) return grouped_cost(a.window, groups, ms);
      return (windowed ? window_error(a.window, ms)
                       : Eigen::Vector2d(model_event_times(ev.cmd_pa, ev.dt_s, ev.oil_temp_c, ms) - t_meas))
          .squaredNorm();
    };
    BvlsResult r = bvls(A, b, lo, hi);
    // The prior may not cost the fit more than k_prior_residual_s: the timing errors the step
    // leaves (on the model, at theta0 + step) may exceed those of the step without the prior
    // by at most that, or the prior's weight is halved, up to kPriorHalvings times, then
    // dropped (the regularisation weight by the discrepancy principle). What a fixed weight
    // leaves is a bias where the data's K1, K2 lie far from the reference along the weak
    // direction, as they do where the model's stroke geometry is off (x_max +10 %, x_free
    // -10 %: e_t23 -3 ms at 5 ms/unit).
    constexpr int kPriorHalvings = 6;
    auto timing_residual_s = [&](const Eigen::VectorXd& du) {
      if (ev.cmd_pa.empty()) return (A.topRows(timing) * du - b.head(timing)).norm();  // linearised
      AdapterState trial = a;
      trial.u += du;
      return std::sqrt(timing_cost(trial));
    };
    double residual_s = k_prior && p.k_prior_residual_s > 0 && r.status == BvlsStatus::kOptimal ? timing_residual_s(r.x) : 0;
    if (residual_s > p.k_prior_residual_s) {
      set_k_prior_rows(0);
      const BvlsResult data_alone = bvls(A, b, lo, hi);
      const double allowed_s =
          (data_alone.status == BvlsStatus::kOptimal ? timing_residual_s(data_alone.x) : 0) + p.k_prior_residual_s;
      for (int halving = 1; residual_s > allowed_s; ++halving) {
        if (halving > kPriorHalvings) {
          k_prior_w = 0;
          r = data_alone;
          break;
        }
        k_prior_w *= 0.5;
        set_k_prior_rows(k_prior_w);
        r = bvls(A, b, lo, hi);
        if (r.status != BvlsStatus::kOptimal) break;
        residual_s = timing_residual_s(r.x);
      }
    }
    if (r.status == BvlsStatus::kOptimal) {
      // Safeguard beyond the thesis: the model is cheap, so the step is checked on it. The
      // detected times of this shift are t = t_model(u) - e; a step whose model times are
      // further from them than now is halved (a backtracking line search).
      Theta0 step = r.x;
      if (p.line_search && !ev.cmd_pa.empty()) {
        // The objective the step minimises, without its damping: the timing errors and the
        // K prior.
        auto cost = [&](const AdapterState& s) {
          double c = timing_cost(s);
          for (int i = 0; i < 2 && k_prior; ++i) c += std::pow(k_prior_w * log_k_over_ref(s, p, i), 2);
          return c;
        };
        const double now = cost(a);
        for (int k = 0; k < 5; ++k) {
          AdapterState trial = a;
          trial.u += step;
          if (cost(trial) < now) break;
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
