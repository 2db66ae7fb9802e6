// Driveline observer: an extended Kalman filter on the 1st-gear driveline that estimates
// the on-coming clutch's torque through the fill and the torque phase (off-going clutch
// still holding, turbine tied to the output by r1).
//
// Why not the quasi-static balance of feedback.hpp: when the on-coming clutch starts to
// drag, the output shaft (1200 N m/rad against the turbine's reflected inertia r1^2 J_t,
// a ~5.5 Hz mode) barely twists less at first: the turbine-output group decelerates, the
// converter answers the turbine's slowing with more torque (dT_t/dw_t ~ -5 N m per rad/s
// near coupling), and only then does the shaft torque fall. Over the first 50 ms of a
// rise the measured shaft torque moves by a quarter of what the balance assumes, so the
// balance reads 3-5 N m where the clutch carries 12-17. This filter carries those
// dynamics instead of freezing them.
//
// States (SI):  w_e engine, w_o output (turbine = r1 w_o), theta shaft twist at the
// output, T_c clutch torque and its rate (an integrated random walk: a ramp is tracked
// without lag), b_e engine-ECU torque bias, o observer output (the observer's own lag),
// b_o observer offset, w_w wheel speed, T_r road load (a random walk).
//   J_e  w_e'   = T_ecu - b_e - T_p(w_e, r1 w_o)
//   J_eq w_o'   = r1 T_t(w_e, r1 w_o) - (r1 - r2) T_c - T_s,   J_eq = J_o + r1^2 J_t
//   T_s         = k theta + c (w_o - fd w_w),   theta' = w_o - fd w_w
//   J_v  w_w'   = fd T_s - T_r
//   tau_o o'    = k theta - o
// Measurements: engine, output, turbine and wheel speeds, the observer's shaft torque
// (o + b_o). Input: the engine ECU's torque. T_p and T_t are the converter's calibrated
// maps (feedback.hpp), linearised by central differences each tick. The wheel is a state,
// not an input: its edge-timed speed, integrated into the twist, drifted by N m.
//
// A pure function of (state, inputs, calibration, dt): no clock, no globals.
#pragma once
#include <Eigen/Dense>

#include "clutch_hil/controller/feedback.hpp"

namespace clutch_hil::controller {

struct DrivelineObserverParams {
  double observer_tau_s = 0.012;           // the torque observer's lag (its filter and speed ages)
  // Measurement noise (1 sigma), measured on the rig before a shift.
  // The engine's speed comes in the 10 ms engine frames and is held over five ticks: its
  // sensor's 1.4 rad/s, counted once per frame.
  double engine_speed_sigma_radps = 3.2;
  double output_speed_sigma_radps = 0.10;
  double turbine_speed_sigma_radps = 1.3;
  double wheel_speed_sigma_radps = 0.04;
  double observer_sigma_nm = 4.0;
  // Process noise: the clutch torque's jerk (continuous white, (N m/s^2)^2 s), the engine
  // ECU's torque noise, slow biases and the road load.
  double clutch_jerk_psd = 1e5;
  double engine_torque_sigma_nm = 1.0;
  double road_load_walk_nmps = 20.0;      // at the wheels
  double engine_bias_walk_nmps = 2.0;     // the engine ECU's torque error drifts with its state
  double observer_offset_sigma_nm = 10.0; // the observer's offset: prior and walk
  double observer_offset_walk_nmps = 2.0;
};

struct DrivelineObserverState {
  static constexpr int kN = 10;
  enum Index { kWe = 0, kWo, kTheta, kTc, kTcRate, kBe, kObs, kBo, kWw, kRoad };
  static constexpr int kMeas = 5;  // engine, output, turbine speed, observer torque, wheel speed
  Eigen::Matrix<double, kN, 1> x = Eigen::Matrix<double, kN, 1>::Zero();
  Eigen::Matrix<double, kN, kN> P = Eigen::Matrix<double, kN, kN>::Zero();
  // Of the last step, for the onset test (onset_glr.hpp): the innovation y - h(x-) and its
  // covariance, the transition matrix and the gain.
  Eigen::Matrix<double, kMeas, 1> innovation = Eigen::Matrix<double, kMeas, 1>::Zero();
  Eigen::Matrix<double, kMeas, kMeas> innovation_cov = Eigen::Matrix<double, kMeas, kMeas>::Identity();
  Eigen::Matrix<double, kN, kN> transition = Eigen::Matrix<double, kN, kN>::Identity();
  Eigen::Matrix<double, kN, kMeas> gain = Eigen::Matrix<double, kN, kMeas>::Zero();
  bool initialised = false;
  double clutch_torque_nm() const { return x(kTc); }
  double clutch_torque_sigma_nm() const;
};

struct DrivelineObserverInputs {
  double engine_radps = 0, output_radps = 0, turbine_radps = 0, wheel_radps = 0;
  double engine_torque_nm = 0;   // the engine ECU's estimate
  double observer_torque_nm = 0; // the output-shaft torque observer
};

// First state from one set of measurements, assuming a driveline in steady state (no
// clutch torque, the twist carrying the observed torque).
DrivelineObserverState driveline_observer_init(const DrivelineObserverInputs& in, const DrivelineCalibration& cal,
                                               const DrivelineObserverParams& p);
// One predict + update step of dt. `clutch_free`: the on-coming clutch certainly carries no
// torque (released, between shifts): its torque is held at zero and its covariance
// cleared, so the biases and speeds converge on the clutch-free driveline.
DrivelineObserverState driveline_observer_step(const DrivelineObserverState& s, const DrivelineObserverInputs& in,
                                               bool clutch_free, double dt, const DrivelineCalibration& cal,
                                               const DrivelineObserverParams& p);

// The (linear) measurement matrix: rows engine, output, turbine speed, observer, wheel speed.
Eigen::Matrix<double, DrivelineObserverState::kMeas, DrivelineObserverState::kN> driveline_measurement_matrix(
    const DrivelineCalibration& cal);
// The converter's turbine torque at the observer's speeds.
double driveline_turbine_torque_nm(const DrivelineObserverState& s, const DrivelineCalibration& cal);

}  // namespace clutch_hil::controller
