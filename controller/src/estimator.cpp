#include "clutch_hil/controller/estimator.hpp"

#include <algorithm>
#include <cmath>

namespace clutch_hil::controller {
namespace {

double sqrt_reg(double dp, double pt) { return dp / std::sqrt(dp + pt); }

// k1_scale: the laminar coefficients' factor at this oil temperature (laminar_k1_scale).
double flow_m3ps(const ClutchModelParams& p, double dp, double k1_scale) {
  if (dp >= 0) return k1_scale * p.k1_fill * dp + p.k2_fill * sqrt_reg(dp, p.sqrt_transition_pa);
  return -(k1_scale * p.k1_drain * -dp + p.k2_drain * sqrt_reg(-dp, p.sqrt_transition_pa));
}

// mu(T) / mu(T_ref) by Andrade's law (> 1 when cold): Region 1's T1 and the laminar K1 follow it.
double viscosity_ratio(const ClutchModelParams& p, double oil_temp_c) {
  const double t = oil_temp_c + 273.15, t_ref = p.region1_ref_temp_c + 273.15;
  return std::exp(p.viscosity_b_k * (1.0 / t - 1.0 / t_ref));
}

double delayed_command(const EstimatorState& s, double dt, const ClutchModelParams& p) {
  const size_t lag = std::min(kDelaySlots - 1, static_cast<size_t>(std::lround(p.delay_s / dt)));
  return s.delay[(s.delay_head + kDelaySlots - lag) % kDelaySlots];
}

}  // namespace

double oil_viscosity_ratio(const ClutchModelParams& p, double oil_temp_c) { return viscosity_ratio(p, oil_temp_c); }

double model_pressure_pa(const ClutchModelParams& p, double x) {
  if (x > p.x_free_m) return (p.f0_n - p.k_return_npm * x) / p.area_m2;                           // (2.13)
  return (p.f0_n + p.k_iso_npm * p.x_free_m - (p.k_return_npm + p.k_iso_npm) * x) / p.area_m2;  // (2.14)
}

double model_stroke_pressure_pa(const ClutchModelParams& p) { return (p.f0_n - p.k_return_npm * p.x_max_m) / p.area_m2; }

double region1_duration_s(const ClutchModelParams& p, double oil_temp_c) {
  return p.region1_s * std::pow(viscosity_ratio(p, oil_temp_c), p.region1_visc_exponent);
}

double laminar_k1_scale(const ClutchModelParams& p, double oil_temp_c) {
  return std::pow(viscosity_ratio(p, oil_temp_c), -p.laminar_visc_exponent);  // pow(x, 0) is 1: exponent 0 is off
}

double model_flow_m3ps(const ClutchModelParams& p, double dp_pa, double oil_temp_c) {
  return flow_m3ps(p, dp_pa, laminar_k1_scale(p, oil_temp_c));
}

EstimatorState initial_estimator_state(const ClutchModelParams& p, double t_s) {
  EstimatorState s;
  s.x_m = p.x_max_m;
  s.t_s = t_s;
  return s;
}

EstimatorState estimator_step(const EstimatorState& s0, double u_cmd, double oil_temp_c, double dt,
                              const ClutchModelParams& p) {
  EstimatorState s = s0;
  s.t_s = s0.t_s + dt;
  s.delay_head = (s0.delay_head + 1) % kDelaySlots;
  s.delay[s.delay_head] = u_cmd;
  const double u = delayed_command(s, dt, p);
  s.reversed = false;
  s.dxdt_mps = 0;

  switch (s.region) {
    case 0:  // released: a fill command starts Region 1
      s.x_m = p.x_max_m;
      s.p_pa = 0;
      if (u > p.fill_start_pa) {
        s.region = 1;
        s.region1_elapsed_s = 0;
        s.fill_start_s = s.t_s;
        s.t23_s = s.t34_s = -1;
        s.p_pa = model_stroke_pressure_pa(p);  // (2.12)
      }
      break;
    case 1:
      s.p_pa = model_stroke_pressure_pa(p);
      s.region1_elapsed_s += dt;
      if (u <= p.fill_start_pa * 0.5) {
        s.region = 0;  // the fill was abandoned
        s.p_pa = 0;
      } else if (s.region1_elapsed_s >= region1_duration_s(p, oil_temp_c)) {
        s.region = 2;
      }
      break;
    case 2:
    case 3: {
      // Sub-steps: the sqrt term makes dx/dt steep where u is close to P.
      constexpr int kSub = 4;
      const double h = dt / kSub;
      const double x_before = s.x_m;
      const double k1_scale = laminar_k1_scale(p, oil_temp_c);
      // Event times are interpolated within the sub-step the piston crossed the level in:
      // the adapter differentiates them with respect to the flow coefficients, and 2 ms
      // steps would hide small changes. (Interpolated over the whole tick, a crossing in an
      // early sub-step read up to 3/4 of a tick late, and t34 moved in jumps as K did.)
      double t23_in_tick_s = -1;
      double span_s = dt;  // the time the sub-steps covered
      for (int i = 0; i < kSub; ++i) {
        const double x_sub = s.x_m;
        const double dp = u - model_pressure_pa(p, s.x_m);
        s.x_m -= h * flow_m3ps(p, dp, k1_scale) / p.area_m2;  // (2.10)
        const auto in_sub = [&](double level) { return (i + std::clamp((x_sub - level) / (x_sub - s.x_m), 0.0, 1.0)) * h; };
        if (t23_in_tick_s < 0 && x_sub > p.x_free_m && s.x_m <= p.x_free_m) t23_in_tick_s = in_sub(p.x_free_m);
        if (s.x_m <= 0) {
          span_s = in_sub(0.0);
          break;
        }
        if (s.x_m >= p.x_max_m) {
          span_s = (i + 1) * h;
          break;
        }
      }
      s.dxdt_mps = (s.x_m - x_before) / dt;
      s.reversed = s.x_m > x_before;
      // x_free crossed in this tick (or before it, had t23 not been set then: its start).
      const double t23_cross_s = s0.t_s + std::max(0.0, t23_in_tick_s);
      if (s.x_m <= 0) {
        if (s.t23_s < 0) s.t23_s = t23_cross_s;
        if (s.t34_s < 0) s.t34_s = s0.t_s + span_s;
        s.x_m = 0;
        s.region = 4;
        s.p4_pa = model_pressure_pa(p, 0);  // continuous at the plates: (2.7)
        s.lpf_active = false;
        s.p_pa = s.p4_pa;
        break;
      }
      if (s.x_m >= p.x_max_m) {  // back at rest: released
        s.x_m = p.x_max_m;
        s.region = 0;
        s.p_pa = 0;
        s.lpf_active = false;
        break;
      }
      s.region = s.x_m <= p.x_free_m ? 3 : 2;
      if (s.region == 3 && s.t23_s < 0) s.t23_s = t23_cross_s;
      const double target = model_pressure_pa(p, s.x_m);
      if (s.lpf_active) {
        s.p_pa += dt / p.return_lpf_tau_s * (target - s.p_pa);
        if (std::abs(s.p_pa - target) < 100.0) s.lpf_active = false;
      } else {
        s.p_pa = target;
      }
      break;
    }
    case 4: {
      s.p4_pa += dt / p.region4_tau_s * (u - s.p4_pa);  // (2.11)
      s.p_pa = s.p4_pa;
      if (s.p4_pa < model_pressure_pa(p, 0)) {
        // Back to Region 3: the piston leaves the plates; the output pressure is smoothed.
        s.region = 3;
        s.x_m = 0;
        s.lpf_active = true;
      }
      break;
    }
    default:
      s = initial_estimator_state(p, s.t_s);
  }
  return s;
}

double model_t34_forecast_s(const EstimatorState& s, double u_cmd_pa, double oil_temp_c, double dt, double horizon_s,
                            const ClutchModelParams& p) {
  if (s.region == 4 || s.t34_s >= 0) return -1;
  EstimatorState f = s;
  for (double t = 0; t < horizon_s; t += dt) {
    f = estimator_step(f, u_cmd_pa, oil_temp_c, dt, p);
    if (f.t34_s >= 0) return f.t34_s;
    if (f.region == 0) return -1;
  }
  return -1;
}

}  // namespace clutch_hil::controller
