// F0 from the inertia phase (beyond the thesis, which left F0 unidentified: chapter 4).
//
// In the inertia phase the on-coming clutch is at the plates (Region 4, (2.14)) and slips:
//   T_c = mu(slip) R N (P A - F0)
// Its torque is taken from the momentum of what it drives, not from the torque observer.
// Once the off-going clutch has vented, the output side and the vehicle take all of it,
// and from the first sample t0 to any later t the shaft's twist drops out of the sum:
//   r2 Int_t0^t T_c = J_o (w_o(t) - w_o(t0)) + (J_v (w_w(t) - w_w(t0)) + T_r (t - t0)) / fd
// With m = mu(slip)/mu (the friction material's calibrated curve), k = mu R N and P the
// model's Region-4 pressure (lag + delay of the command, independent of K1 and K2), and
//   y(t) = J_o w_o(t) + (J_v w_w(t) + T_r (t - t0)) / fd,
//   I1(t) = Int_t0^t m P,  I2(t) = Int_t0^t m,
// every sample satisfies  y - r2 k A I1 = c - r2 k F0 I2:  a line in I2 whose slope gives F0,
// fitted by least squares over all samples (the speeds' tooth-spacing errors, 0.2 % per
// tooth, average out over the window; two end-point speeds would not average them).
//
// Why not a line through (P, T) samples with its slope free: P spans 300-400 kPa in the
// inertia phase and F0 / A is ~115 kPa, so the intercept is extrapolated three spans; on
// the plant the torque observer's lag and its acceleration-dependent error (~8 N m at the
// shaft in the inertia phase) put such a line's F0 60-90 % high. The slope mu R N A is the
// bench-tested friction curve the feed-forward uses too.
// Sensitivities (100-130 N m of clutch torque, F0 ~1000 N): 1 N m of torque unaccounted
// for (an off-going clutch still dragging) ~ 1 / (mu(slip) R N) ~ 15-18 N; 1 % of vehicle
// inertia ~ 1 % of F0; 1 % of mu ~ 2 % of F0. With the speeds' noise one inertia phase
// gives F0 within ~3 % (rms); the adapter averages shifts.
//
// A pure function of the samples and calibrations.
#pragma once
#include <string>
#include <vector>

#include "clutch_hil/controller/closed_loop.hpp"
#include "clutch_hil/controller/feedback.hpp"

namespace clutch_hil::controller {

struct F0IdentificationParams {
  // After the later of the hand-over and the detected t34: the off-going clutch's venting
  // (tau ~40 ms) and the shaft's answer to the hand-over have died out.
  double settle_s = 0.10;
  int min_samples = 20;
  double min_window_s = 0.06;   // shorter windows: no estimate
};

// Samples of one inertia phase, collected by the shift controller.
struct InertiaPhaseSamples {
  std::vector<double> t_s, output_radps, wheel_radps, pressure_pa, mu_ratio;
  double road_load_nm = 0;      // at the wheels (the driveline observer's, at the hand-over)
  bool road_load_known = false;
  void clear() { *this = InertiaPhaseSamples{}; }
};

struct F0Fit {
  bool ok = false;
  double f0_n = 0;
  double window_s = 0;
  double clutch_torque_nm = 0;  // mean over the window, from the momentum
  std::string why;              // when not ok
};

F0Fit identify_f0(const InertiaPhaseSamples& s, const DrivelineCalibration& d, const ClutchTorqueMap& map,
                  const F0IdentificationParams& p);

}  // namespace clutch_hil::controller
