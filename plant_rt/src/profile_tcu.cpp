#include "clutch_hil/plant/profile_tcu.hpp"

#include "clutch_hil/plant/bus_frames.hpp"

namespace clutch_hil::plant {
namespace proto = clutch_hil::protocol;

std::vector<proto::IdFilter> ProfileTcu::filters() {
  return {{proto::TcmTorqueObs::kId, 0x7FF}, {proto::PlantStatus::kId, 0x7FF}, {proto::TcmSpeeds::kId, 0x7FF},
          {proto::EcmEngine::kId, 0x7FF}};
}

proto::RxCounters ProfileTcu::counters() const {
  proto::RxCounters all;
  all += obs_rx_.counters();
  all += status_rx_.counters();
  all += speeds_rx_.counters();
  all += engine_rx_.counters();
  return all;
}

std::optional<proto::CanFrame> ProfileTcu::on_frame(const proto::TimedFrame& tf, int64_t now) {
  switch (tf.frame.id) {
    case proto::PlantStatus::kId:
      if (status_rx_.on_frame(tf.frame, tf.timestamp_ns, now) == proto::DecodeError::kNone) {
        const auto sample = status_rx_.latest(now);
        resetting_ = sample->value.sequence_reset != 0;
        if (resetting_) shift_start_ms_ = -1;
        if (sample->value.sequence_done) done_ = true;
      }
      return std::nullopt;
    case proto::TcmSpeeds::kId:
      speeds_rx_.on_frame(tf.frame, tf.timestamp_ns, now);
      return std::nullopt;
    case proto::EcmEngine::kId:
      engine_rx_.on_frame(tf.frame, tf.timestamp_ns, now);
      return std::nullopt;
    case proto::TcmTorqueObs::kId: {
      if (obs_rx_.on_frame(tf.frame, tf.timestamp_ns, now) != proto::DecodeError::kNone) return std::nullopt;
      plant_time_ms_ = obs_rx_.latest(now)->value.plant_sim_time_ms;
      if (!resetting_ && shift_start_ms_ < 0) shift_start_ms_ = plant_time_ms_;
      const double since_s = shift_start_ms_ < 0 ? 0.0 : (plant_time_ms_ - shift_start_ms_) * 1e-3;
      const auto pt = profile_.at(since_s);
      proto::TcuVfsCmd cmd;
      cmd.onc_pressure_cmd_kpa = shift_start_ms_ < 0 ? 0.0 : pt.onc_pa / 1e3;
      cmd.ofg_pressure_cmd_kpa = pt.ofg_pa / 1e3;
      cmd.plant_time_echo_ms = static_cast<double>(plant_time_echo_raw(plant_time_ms_ * 1e-3)) * 0.01;
      proto::CanFrame f;
      proto::encode(cmd, counter_, f);
      counter_ = static_cast<uint8_t>((counter_ + 1) % 15);
      ++answered_;
      return f;
    }
    default:
      return std::nullopt;
  }
}

}  // namespace clutch_hil::plant
