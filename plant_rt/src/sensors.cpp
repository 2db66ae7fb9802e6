#include "clutch_hil/plant/sensors.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace clutch_hil::plant {

SpeedSensorState make_speed_sensor(const SensorParams& p, std::mt19937_64& rng) {
  SpeedSensorState s;
  const double nominal = 2 * std::numbers::pi / p.speed_teeth;
  std::normal_distribution<double> err(0.0, p.tooth_error);
  double sum = 0;
  for (int i = 0; i < p.speed_teeth; ++i) {
    s.pitch_rad.push_back(nominal * (1.0 + err(rng)));
    sum += s.pitch_rad.back();
  }
  for (double& v : s.pitch_rad) v *= 2 * std::numbers::pi / sum;  // teeth add up to one turn
  return s;
}

void update_speed_sensor(SpeedSensorState& s, double t0, double t1, double w0, double w1, const SensorParams& p,
                         std::mt19937_64& rng) {
  std::normal_distribution<double> jitter(0.0, p.edge_jitter_s);
  const double dt = t1 - t0;
  // Angle within the tick is quadratic in time (speed linear); edges solved for.
  double a_start = s.angle_rad;
  double tau = 0;  // time into the tick of the last processed point
  const double acc = (w1 - w0) / dt;
  for (int guard = 0; guard < 10000; ++guard) {
    const double pitch = s.pitch_rad[static_cast<size_t>(s.tooth)];
    const double need = pitch - a_start;
    // Solve w(tau) integrated from tau: (w0 + acc tau) h + acc h^2 / 2 = need.
    const double wt = w0 + acc * tau;
    double h;
    if (std::abs(acc) < 1e-12) h = wt > 0 ? need / wt : 1e9;
    else {
      const double disc = wt * wt + 2 * acc * need;
      h = disc < 0 ? 1e9 : (-wt + std::sqrt(disc)) / acc;
    }
    if (!(h >= 0) || tau + h > dt) {
      s.angle_rad = a_start + wt * (dt - tau) + 0.5 * acc * (dt - tau) * (dt - tau);
      break;
    }
    tau += h;
    const double edge = t0 + tau + jitter(rng);
    if (s.last_edge_s >= 0 && edge > s.last_edge_s) {
      s.interval_s = edge - s.last_edge_s;
      s.measured_radps = pitch / s.interval_s;
      s.valid = true;
    }
    s.last_edge_s = edge;
    s.tooth = (s.tooth + 1) % static_cast<int>(s.pitch_rad.size());
    a_start = 0;
  }
  // No edge for a long time: the wheel has (nearly) stopped.
  if (s.last_edge_s >= 0 && t1 - s.last_edge_s > 0.2) {
    s.measured_radps = 0;
  }
}

double speed_age_s(const SpeedSensorState& s, double t) {
  if (s.last_edge_s < 0) return 0;
  return std::clamp(t - s.last_edge_s + 0.5 * s.interval_s, 0.0, 0.2);
}

TorqueObserverOutput update_torque_observer(TorqueObserverState& s, double dt, double w_o_measured, double age_o,
                                            double w_w_measured, double age_w, const DrivelineParams& d,
                                            const SensorParams& p, std::mt19937_64& rng) {
  // Both speeds brought to now with the (filtered) wheel acceleration; the output turns
  // final_drive times faster (shaft twist rates are small beside it).
  const double w_w = w_w_measured + s.wheel_accel_radps2 * age_w;
  const double w_o = w_o_measured + d.final_drive * s.wheel_accel_radps2 * age_o;
  const double j_v = d.vehicle_mass_kg * d.wheel_radius_m * d.wheel_radius_m;
  const double v = d.wheel_radius_m * w_w;
  const double road = d.wheel_radius_m * (d.vehicle_mass_kg * 9.81 * (d.rolling_coeff + d.grade) +
                                          0.5 * d.air_density_kgpm3 * d.drag_area_m2 * v * v);
  if (!s.initialised) {
    s.wheel_filtered_radps = w_w;
    s.twist_rad = road / d.final_drive / d.shaft_stiffness_nmprad;
    s.torque_filtered_nm = road / d.final_drive;
    s.initialised = true;
  }
  // Wheel acceleration from a filtered derivative (50 ms), the slow but drift-free path.
  const double tau_w = 0.05;
  const double w_prev = s.wheel_filtered_radps;
  s.wheel_filtered_radps += dt / tau_w * (w_w - s.wheel_filtered_radps);
  s.wheel_accel_radps2 += dt / tau_w * ((s.wheel_filtered_radps - w_prev) / dt - s.wheel_accel_radps2);
  const double twist_vehicle = (j_v * s.wheel_accel_radps2 + road) / d.final_drive / d.shaft_stiffness_nmprad;
  // Fast path: integrate the measured twist rate; pull toward the vehicle-implied twist.
  const double pull = 1.0;  // 1/s
  s.twist_rad += dt * ((w_o - d.final_drive * w_w) + pull * (twist_vehicle - s.twist_rad));
  const double raw = d.shaft_stiffness_nmprad * s.twist_rad;
  s.torque_filtered_nm += dt / p.observer_tau_s * (raw - s.torque_filtered_nm);
  s.since_reset_s += dt;
  std::normal_distribution<double> noise(0.0, p.observer_noise_nm);
  TorqueObserverOutput out;
  out.torque_nm = s.torque_filtered_nm + noise(rng);
  out.valid = s.since_reset_s >= p.observer_settle_s;
  out.quality = out.valid ? 7 : static_cast<int>(7.0 * s.since_reset_s / p.observer_settle_s);
  return out;
}

double engine_torque_estimate_nm(double true_torque_nm, const SensorParams& p, std::mt19937_64& rng) {
  std::normal_distribution<double> noise(0.0, p.engine_torque_noise_nm);
  return true_torque_nm * (1.0 + p.engine_torque_bias) + noise(rng);
}

}  // namespace clutch_hil::plant
