// What the TCU would see of the plant: speed sensors, the output-shaft torque observer and
// the engine ECU's torque estimate. Each is a pure update of an explicit state struct
// (the random generator included, seeded per run), so a run is reproducible bit for bit.
//
// Speed sensor: a toothed wheel of N teeth (with a fixed spacing error per tooth); the
// speed is the tooth pitch over the time between the last two edges, edge times carrying
// timer jitter (as a TCU's period-measuring input capture does). Quantisation comes from
// the finite tooth count: the value changes only at edges.
// Torque observer (plant side, from output and wheel speed): the shaft twist integrated
// from the measured relative speed, pulled toward the twist the vehicle's acceleration
// implies (a complementary filter), times the shaft stiffness, low-passed (lag) and noisy.
#pragma once
#include <cstdint>
#include <random>
#include <vector>

#include "clutch_hil/plant/params.hpp"

namespace clutch_hil::plant {

struct SpeedSensorState {
  double angle_rad = 0;        // angle since the last edge
  int tooth = 0;               // index of the next tooth edge
  double last_edge_s = -1;
  double interval_s = 0;       // between the last two edges
  double measured_radps = 0;
  bool valid = false;
  std::vector<double> pitch_rad;  // per tooth, with spacing error
};

SpeedSensorState make_speed_sensor(const SensorParams& p, std::mt19937_64& rng);
// Advances by one tick from t0 to t1 with the true speed going w0 -> w1 (linear).
void update_speed_sensor(SpeedSensorState& s, double t0, double t1, double w0, double w1, const SensorParams& p,
                         std::mt19937_64& rng);

struct TorqueObserverState {
  double twist_rad = 0;
  double wheel_filtered_radps = 0;
  double wheel_accel_radps2 = 0;
  double torque_filtered_nm = 0;
  double since_reset_s = 0;
  bool initialised = false;
};

struct TorqueObserverOutput {
  double torque_nm;
  bool valid;
  int quality;  // 0..7
};

// How old a sensor's speed is at t: it is the mean over the last edge interval, so it
// belongs to the middle of that interval.
double speed_age_s(const SpeedSensorState& s, double t_s);

// The observer matches the two speeds in time (each is advanced by its age times the
// acceleration) before integrating their difference: the wheel's edges are 3x sparser
// than the output's, and while the car accelerates that age difference alone would
// read as a twist rate, a bias of tens of N m through the drift correction.
TorqueObserverOutput update_torque_observer(TorqueObserverState& s, double dt, double output_radps, double output_age_s,
                                            double wheel_radps, double wheel_age_s, const DrivelineParams& d,
                                            const SensorParams& p, std::mt19937_64& rng);

// The engine ECU's broadcast torque: biased and noisy estimate of the true torque.
double engine_torque_estimate_nm(double true_torque_nm, const SensorParams& p, std::mt19937_64& rng);

}  // namespace clutch_hil::plant
