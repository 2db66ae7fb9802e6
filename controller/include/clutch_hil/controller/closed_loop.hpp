// Closed-loop slopes theta2 = {s3, s4} (thesis section 3.2.1): PI loops on the torque-ratio
// change in the torque phase and on the speed-ratio change in the inertia phase.
//
// Torque phase: the on-coming clutch torque follows a ramp from 0 to the turbine torque
// over T_tp (the torque ratio going from 1st to 2nd); its pressure is the Region-4
// feed-forward P = (T / (mu R N) + F0) / A plus a PI on the torque error; the off-going
// clutch is commanded just above the torque it still has to carry, so there is neither
// tie-up (both holding) nor neutral (neither holding).
// Inertia phase: the speed ratio follows a ramp from ratio_1 to ratio_2 over T_ip; the
// pressure is the feed-forward of turbine torque plus the torque that decelerates the
// turbine side, plus a PI on the speed-ratio error. Lock-up when the slip is small.
#pragma once

namespace clutch_hil::controller {

// Region-4 capacity T = mu(slip) R N (P A - F0), with the friction material's calibrated
// curve mu(slip) = mu + mu_slope tanh(|slip| / slip_ref) (from its bench test).
struct ClutchTorqueMap {
  double mu = 0.12, radius_m = 0.075, area_m2 = 0.008, f0_n = 920;
  int faces = 6;
  double mu_slope = 0.03, slip_ref_radps = 20.0;
  double mu_at(double slip_radps) const;
  // Pressure for a torque at a slip (the map's default slip: a slipping clutch).
  double pressure_for(double torque_nm, double slip_radps = 1e3) const;
};

struct ClosedLoopParams {
  // A short torque phase: the output torque falls toward r2 T_t while the on-coming clutch
  // takes over, so the longer the hand-over the deeper the dip (150 ms: dip 52-60 N m,
  // shift 0.62 s; 50 ms: 38-50 N m, 0.52 s, and less clutch energy; a faster on-coming
  // pressure rise within the phase only deepens it). Calibrated on three plants.
  double torque_phase_s = 0.05;
  double inertia_phase_s = 0.30;
  double kp_torque_papnm = 600, ki_torque_papnms = 15000;
  double kp_ratio_pa = 150e3, ki_ratio_pas = 1.5e6;
  double ofg_margin = 1.15;        // OFG capacity over the torque it must still carry
  double ofg_floor_nm = 5;
  double lock_slip_radps = 2.0;
  double lock_pa = 1.2e6;
  double lock_ramp_paps = 6e6;
};

struct Pi {
  double integral = 0;
  double step(double error, double dt, double kp, double ki, double lo, double hi);
};

}  // namespace clutch_hil::controller
