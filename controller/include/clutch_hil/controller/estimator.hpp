// The controller's low-order model of the on-coming clutch (thesis section 2.4), run every
// control tick on the pressure command alone: it estimates piston position x, clutch
// pressure P, the region, and the model's transition times t23 and t34.
//
//   Region 1 (2.12): P = (F0 - K x_max) / A for a time T1(oil temperature) after the fill
//                    command starts (the feed line fills; the piston has not moved).
//   Region 2 (2.13): P = (F0 - K x) / A
//   Region 3 (2.14): P = (F0 + K_is x_free - (K + K_is) x) / A,  x <= x_free
//   Regions 2-3:     dP = u - P (2.8),  Q = K1 dP + K2 sqrt(dP) (2.9), with separate
//                    fill and drain coefficients (ball-check valve), dx/dt = -Q / A (2.10);
//                    K1, the laminar (Hagen-Poiseuille) part, scales with the oil's
//                    fluidity: K1(T) = K1 (mu(T_ref) / mu(T))^laminar_visc_exponent, K2
//                    (the orifice's turbulent part) does not (beyond the thesis, which
//                    ran at one temperature; K1 is stated, adapted and stored at T_ref)
//   Region 4 (2.11): P/u = exp(-T_d s) / (1 + T_p s) once the piston is at the plates
//   4 -> 3:          when the Region-4 pressure falls below the Region-3 bound (2.7),
//                    with a first-order low-pass on the output pressure so it does not
//                    jump down to (2.7) (section 2.5.2).
// u is the command after the VFS transport delay T_d. A pure function of explicit state.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>

namespace clutch_hil::controller {

struct ClutchModelParams {
  // Geometry (nominal, from the clutch drawing)
  double area_m2 = 0.008;
  double x_max_m = 2.0e-3;
  double x_free_m = 0.6e-3;
  double k_return_npm = 60.0e3;
  double k_iso_npm = 1.0e6;
  double f0_n = 920.0;            // adapted (theta0)
  // Flow (adapted: the fill pair is theta0's K1, K2). Defaults: the calibration fitted on
  // the nominal plant by tests/controller/model_validation_test.cpp (Table 2.1).
  double k1_fill = 1.76e-10;      // m^3/(s Pa)
  double k2_fill = 1.01e-7;       // m^3/(s Pa^0.5)
  double k1_drain = 4.1e-11;
  double k2_drain = 2.88e-8;
  double sqrt_transition_pa = 500;  // sqrt(dP) regularised below this (numerical only)
  // Region 1
  double region1_s = 0.039;       // line-fill time at the reference temperature
  double region1_ref_temp_c = 80;
  double region1_visc_exponent = 0.37;  // T1 ~ viscosity^exponent
  double viscosity_b_k = 3200;    // Andrade constant of the oil
  // K1 ~ (1 / viscosity)^this; 0: the flow as at the reference temperature whatever the oil.
  double laminar_visc_exponent = 1.0;
  double fill_start_pa = 50e3;    // a command above this starts a fill (Region 1)
  // Region 4 and the VFS
  double delay_s = 0.005;         // T_d
  double region4_tau_s = 0.011;   // T_p
  double return_lpf_tau_s = 0.030;  // 4 -> 3 low-pass
};

inline constexpr size_t kDelaySlots = 64;

struct EstimatorState {
  int region = 0;                 // 0 released (piston at rest, no fill), 1..4
  double x_m = 0;                 // piston position (x_max at rest)
  double p_pa = 0;                // estimated clutch pressure (output)
  double p4_pa = 0;               // Region-4 lag state
  double region1_elapsed_s = 0;
  bool lpf_active = false;        // smoothing a 4 -> 3 return
  double t_s = 0;                 // time of this state
  double t23_s = -1;              // model t23 in this fill (x crosses x_free)
  double t34_s = -1;              // model t34 (x reaches the plates)
  double fill_start_s = -1;
  bool reversed = false;          // x moved back toward rest this tick (under-stroke sign)
  double dxdt_mps = 0;
  std::array<double, kDelaySlots> delay{};  // command history for T_d
  uint32_t delay_head = 0;
};

// The Region-2 stroke L2 = x_max - x_free: the piston's travel from rest to the plates'
// contact (the adapter's fourth theta0 entry, adapter.hpp).
inline double region2_stroke_m(const ClutchModelParams& p) { return p.x_max_m - p.x_free_m; }
// Quasi-static pressure of Regions 2-3 at piston position x, (2.13)/(2.14).
double model_pressure_pa(const ClutchModelParams& p, double x_m);
// The estimated stroke pressure, (2.6): what the piston needs to leave its rest.
double model_stroke_pressure_pa(const ClutchModelParams& p);
double region1_duration_s(const ClutchModelParams& p, double oil_temp_c);
// mu(T) / mu(T_ref) of the oil by Andrade's law (> 1 when cold), T_ref = region1_ref_temp_c.
double oil_viscosity_ratio(const ClutchModelParams& p, double oil_temp_c);
// K1's factor at this oil temperature: (mu(T_ref) / mu(T))^laminar_visc_exponent, 1 at T_ref.
double laminar_k1_scale(const ClutchModelParams& p, double oil_temp_c);
// The model's flow into the chamber (> 0) or out of it at a pressure drop dp (supply minus
// chamber) and this oil temperature: K1(T) dp + K2 sqrt(dp) (2.9), the drain's for dp < 0.
double model_flow_m3ps(const ClutchModelParams& p, double dp_pa, double oil_temp_c);

EstimatorState initial_estimator_state(const ClutchModelParams& p, double t_s);
// One control tick of length dt with pressure command u (Pa, before the VFS delay).
EstimatorState estimator_step(const EstimatorState& s, double u_cmd_pa, double oil_temp_c, double dt,
                              const ClutchModelParams& p);
// The time (s, the estimator's clock) the model's piston would reach the plates were the
// command held at u from the next tick on, within horizon_s of s.t_s; -1: not within it (or
// at the plates already). The commands already in the VFS delay line play out first.
double model_t34_forecast_s(const EstimatorState& s, double u_cmd_pa, double oil_temp_c, double dt, double horizon_s,
                            const ClutchModelParams& p);

}  // namespace clutch_hil::controller
