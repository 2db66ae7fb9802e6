#include "clutch_hil/plant/bus_frames.hpp"

#include <cmath>

namespace clutch_hil::plant {
namespace {
constexpr double kRadpsToRpm = 60.0 / (2.0 * 3.14159265358979323846);
}

FrameSchedule make_schedule(const PlantParams& p) {
  FrameSchedule s;
  s.engine_every = std::max(1, static_cast<int>(std::lround(protocol::EcmEngine::kCycleTime_ms * 1e-3 / p.frame_period_s)));
  s.status_every = std::max(1, static_cast<int>(std::lround(protocol::PlantStatus::kCycleTime_ms * 1e-3 / p.frame_period_s)));
  return s;
}

protocol::TcmSpeeds speeds_message(const PlantSim& sim) {
  const SensorReadings& r = sim.sensors();
  protocol::TcmSpeeds m;
  m.turbine_speed_rpm = r.turbine_radps * kRadpsToRpm;
  m.output_speed_rpm = r.output_radps * kRadpsToRpm;
  m.wheel_speed_rpm = r.wheel_radps * kRadpsToRpm;
  m.turbine_speed_valid = r.turbine_valid;
  m.output_speed_valid = r.output_valid;
  m.wheel_speed_valid = r.wheel_valid;
  return m;
}

protocol::TcmTorqueObs observer_message(const PlantSim& sim) {
  const SensorReadings& r = sim.sensors();
  protocol::TcmTorqueObs m;
  m.output_shaft_torque_nm = r.observer_torque_nm;
  m.obs_valid = r.observer_valid;
  m.obs_quality = static_cast<uint32_t>(r.observer_quality);
  m.plant_sim_time_ms = static_cast<double>(plant_time_raw(sim.time_s())) * 0.01;
  return m;
}

protocol::EcmEngine engine_message(const PlantSim& sim) {
  const SensorReadings& r = sim.sensors();
  protocol::EcmEngine m;
  m.engine_speed_rpm = r.engine_radps * kRadpsToRpm;
  m.engine_torque_nm = r.engine_torque_nm;
  m.engine_torque_valid = 1;
  m.pedal_position_pct = 100.0 * sim.pedal();
  return m;
}

protocol::PlantStatus status_message(const PlantSim& sim, int plant_mode) {
  protocol::PlantStatus m;
  m.gear_engaged = static_cast<uint32_t>(sim.gear_engaged());
  m.oil_temperature_degc = sim.params().oil.temperature_c;
  m.line_pressure_kpa = sim.params().oil.line_pressure_pa / 1e3;
  m.sequence_index = static_cast<uint32_t>(sim.sequence_index() % 4096);
  m.sequence_reset = sim.phase() == SequencePhase::kResetting;
  m.sequence_done = sim.done();
  m.plant_mode = static_cast<uint32_t>(plant_mode);
  return m;
}

uint64_t plant_time_raw(double t_s) { return static_cast<uint64_t>(std::llround(t_s * 1e5)); }
uint32_t plant_time_echo_raw(double t_s) { return static_cast<uint32_t>(plant_time_raw(t_s) & 0xFFFFF); }
uint32_t echo_raw_of(const protocol::TcuVfsCmd& cmd) {
  return static_cast<uint32_t>(std::llround(cmd.plant_time_echo_ms * 100.0)) & 0xFFFFF;
}

}  // namespace clutch_hil::plant
