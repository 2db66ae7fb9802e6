#include "clutch_hil/controller/bus_port.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace clutch_hil::controller {
namespace proto = clutch_hil::protocol;
namespace {
constexpr double kRpmToRadps = 2.0 * 3.14159265358979323846 / 60.0;
}

ControllerBusPort::ControllerBusPort(proto::Transport* bus, PortClock clock) : bus_(bus), clock_(clock) {
  bus_->set_filters({{proto::TcmSpeeds::kId, 0x7FF}, {proto::TcmTorqueObs::kId, 0x7FF}, {proto::EcmEngine::kId, 0x7FF},
                     {proto::PlantStatus::kId, 0x7FF}});
}

int ControllerBusPort::poll(std::chrono::nanoseconds wait, int64_t now_ns) {
  int periods = 0;
  for (;;) {
    proto::TimedFrame tf;
    const auto st = bus_->receive(tf, wait);
    if (st == proto::IoStatus::kTimeout) break;
    if (st != proto::IoStatus::kOk)
      throw std::runtime_error(fmt::format("CAN receive on {}: {} {}", bus_->describe(), proto::to_string(st), bus_->last_error()));
    wait = std::chrono::nanoseconds(0);
    if (clock_ == PortClock::kPlantPeriods)  // the period this frame belongs to
      tf.timestamp_ns = plant_time_ns() + int64_t{proto::TcmTorqueObs::kCycleTime_ms} * 1'000'000;
    const int64_t now = clock_ == PortClock::kPlantPeriods ? tf.timestamp_ns : std::max(now_ns, tf.timestamp_ns);
    switch (tf.frame.id) {
      case proto::TcmSpeeds::kId: speeds_.on_frame(tf.frame, tf.timestamp_ns, now); break;
      case proto::EcmEngine::kId: engine_.on_frame(tf.frame, tf.timestamp_ns, now); break;
      case proto::PlantStatus::kId:
        if (status_.on_frame(tf.frame, tf.timestamp_ns, now) == proto::DecodeError::kNone)
          done_ = status_.latest(now)->value.sequence_done != 0;
        break;
      case proto::TcmTorqueObs::kId:
        if (obs_.on_frame(tf.frame, tf.timestamp_ns, now) == proto::DecodeError::kNone) {
          plant_time_ms_ = obs_.latest(now)->value.plant_sim_time_ms;
          ++periods;
        }
        break;
      default: ++unknown_; break;
    }
    // One plant period at a time (TCM_TorqueObs closes it): the controller steps once per
    // period even when frames queue up (a slow wake-up, a replayed log).
    if (periods > 0) break;
  }
  return periods;
}

ControllerInputs ControllerBusPort::inputs(int64_t now, double t_s) const {
  ControllerInputs in;
  in.t_s = t_s;
  if (auto s = speeds_.latest(now)) {
    // All three: the driveline observer needs the wheel speed as much as the other two.
    in.speeds_fresh = s->fresh && s->value.turbine_speed_valid && s->value.output_speed_valid && s->value.wheel_speed_valid;
    in.turbine_radps = s->value.turbine_speed_rpm * kRpmToRadps;
    in.output_radps = s->value.output_speed_rpm * kRpmToRadps;
    in.wheel_radps = s->value.wheel_speed_rpm * kRpmToRadps;
  }
  if (auto o = obs_.latest(now)) {
    in.observer_fresh = o->fresh;
    in.observer_torque_nm = o->value.output_shaft_torque_nm;
    in.observer_valid = o->value.obs_valid != 0;
  }
  if (auto e = engine_.latest(now)) {
    in.engine_fresh = e->fresh && e->value.engine_torque_valid;
    in.engine_radps = e->value.engine_speed_rpm * kRpmToRadps;
    in.engine_torque_nm = e->value.engine_torque_nm;
    in.pedal = e->value.pedal_position_pct / 100.0;
  }
  if (auto st = status_.latest(now)) {
    in.status_fresh = st->fresh;
    in.gear_engaged = static_cast<int>(st->value.gear_engaged);
    in.sequence_reset = st->value.sequence_reset != 0;
    in.oil_temp_c = st->value.oil_temperature_degc;
  }
  in.corrupt_frames = counters().rejected_total();
  return in;
}

void ControllerBusPort::send_command(const ControllerOutputs& out) {
  proto::TcuVfsCmd cmd;
  cmd.onc_pressure_cmd_kpa = out.onc_pa / 1e3;
  cmd.ofg_pressure_cmd_kpa = out.ofg_pa / 1e3;
  const uint64_t raw = static_cast<uint64_t>(std::llround(plant_time_ms_ * 100.0));
  cmd.plant_time_echo_ms = static_cast<double>(raw & 0xFFFFF) * 0.01;
  proto::CanFrame f;
  proto::encode(cmd, ctr_cmd_, f);
  ctr_cmd_ = static_cast<uint8_t>((ctr_cmd_ + 1) % 15);
  const auto st = bus_->send(f);
  if (st != proto::IoStatus::kOk && st != proto::IoStatus::kBusy)
    throw std::runtime_error(fmt::format("CAN send on {}: {} {}", bus_->describe(), proto::to_string(st), bus_->last_error()));
}

void ControllerBusPort::send_status(const ControllerOutputs& out, int strategy, int64_t learned_version) {
  proto::TcuStatus m;
  m.shift_phase = static_cast<uint32_t>(out.phase);
  m.est_region = static_cast<uint32_t>(std::clamp(out.region, 0, 4));
  m.current_gear = static_cast<uint32_t>(out.current_gear);
  m.target_gear = static_cast<uint32_t>(out.target_gear);
  m.strategy = static_cast<uint32_t>(out.phase == Phase::kAborted ? 2 : strategy);
  m.fault_flags = out.faults;
  m.learned_version = static_cast<uint32_t>(learned_version % 65536);
  proto::CanFrame f;
  proto::encode(m, ctr_status_, f);
  ctr_status_ = static_cast<uint8_t>((ctr_status_ + 1) % 15);
  bus_->send(f);
}

proto::RxCounters ControllerBusPort::counters() const {
  proto::RxCounters c;
  c += speeds_.counters();
  c += obs_.counters();
  c += engine_.counters();
  c += status_.counters();
  return c;
}

}  // namespace clutch_hil::controller
