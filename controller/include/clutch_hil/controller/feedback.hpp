// Torque feedback (thesis section 3.1): the on-coming clutch torque computed from the
// output-shaft torque observer and the engine ECU's torque through the gear kinematics,
// and the detection of t23 (torque capacity gained) and t34 (piston fully stroked) from
// it, robust to the observer's noise and lag.
//
// Torque phase (off-going clutch still holding, turbine tied to the output in 1st):
//   T_os = r1 (T_t - J_t a_t) - (r1 - r2) T_onc - J_o a_o
//   =>  T_onc = (r1 (T_t - J_t a_t) - J_o a_o - T_os) / (r1 - r2)
// Inertia phase (off-going clutch released):  T_onc = (T_os + J_o a_o) / r2
// T_t from the converter's calibrated maps, as a TCU does: T_t = TR(SR) C(SR) w_e^2
// (capacity curve C(SR) = C0 (1 - SR^8)); no engine acceleration needed, which the 10 ms
// engine frames could not give.
//
// Detection: t23 is where the clutch torque ramp of Region 3 starts. Once the estimate has
// risen clearly above the noise (high threshold), a line fitted to the samples between
// the low and high thresholds is extrapolated back to zero, and the known lag of the
// observer chain is subtracted. t34 is where the Region-4 pressure rise makes the torque
// jump past what the isolation spring alone can give (its full compression), again lag
// compensated and refined by the slope of the jump.
#pragma once
#include <deque>
#include <vector>

namespace clutch_hil::controller {

struct DrivelineCalibration {
  double ratio_1 = 4.0, ratio_2 = 2.3;
  double turbine_inertia_kgm2 = 0.06, output_inertia_kgm2 = 0.05;
  double tc_stall_torque_ratio = 2.0, tc_coupling_sr = 0.88;
  double tc_capacity_nms2 = 3.6e-3;
};

double converter_torque_ratio(const DrivelineCalibration& c, double speed_ratio);
double turbine_torque_nm(const DrivelineCalibration& c, double engine_radps, double turbine_radps);
double onc_torque_torque_phase_nm(const DrivelineCalibration& c, double turbine_torque_nm, double turbine_accel,
                                  double output_accel, double output_shaft_torque_nm);
double onc_torque_inertia_phase_nm(const DrivelineCalibration& c, double output_accel, double output_shaft_torque_nm);

struct DetectorParams {
  double low_nm = 4.0;         // below: noise (of the 10 ms average)
  double high_nm = 14.0;       // above: surely torque
  int average = 5;             // samples averaged before thresholds (2 ms each)
  double lag_s = 0.024;        // observer + sensor chain lag, and the average's (calibrated)
  double region3_max_nm = 32;  // torque the isolation spring alone can give (mu R N K_is x_free)
  double region4_margin = 1.25;
};

// Per-shift detector of t23 and t34 from (t, clutch torque estimate) samples.
struct DetectorState {
  std::vector<double> t_s, torque_nm;  // averaged samples since the fill started
  std::deque<double> window;
  double t23_s = -1, t34_s = -1;
};

void detector_reset(DetectorState& s);
// Adds one sample; sets t23_s / t34_s once each is detected (times lag-compensated).
void detector_add(DetectorState& s, double t_s, double torque_nm, const DetectorParams& p);

}  // namespace clutch_hil::controller
