// A stand-in TCU for plant tests and benchmarks: plays an open-loop pressure profile
// from the start of each shift (the end of the bench reset seen in PLANT_Status) and
// answers every TCM_TorqueObs with a TCU_VfsCmd echoing its plant time, which is all a
// lockstep plant needs. Every frame goes through the real decode and E2E checks.
#pragma once
#include <cstdint>
#include <optional>

#include "clutch_hil/plant/profile.hpp"
#include "clutch_hil/protocol/receiver.hpp"
#include "clutch_hil/protocol/transport.hpp"
#include "clutch_hil_messages.hpp"

namespace clutch_hil::plant {

class ProfileTcu {
 public:
  explicit ProfileTcu(Profile profile) : profile_(std::move(profile)) {}
  // One received frame; returns the command to send when it was a plant period's last frame.
  std::optional<protocol::CanFrame> on_frame(const protocol::TimedFrame& tf, int64_t now_ns);
  bool done() const { return done_; }
  uint64_t answered() const { return answered_; }
  double plant_time_s() const { return plant_time_ms_ * 1e-3; }
  protocol::RxCounters counters() const;
  static std::vector<protocol::IdFilter> filters();

 private:
  Profile profile_;
  protocol::Receiver<protocol::TcmTorqueObs> obs_rx_;
  protocol::Receiver<protocol::PlantStatus> status_rx_;
  protocol::Receiver<protocol::TcmSpeeds> speeds_rx_;
  protocol::Receiver<protocol::EcmEngine> engine_rx_;
  uint8_t counter_ = 0;
  double shift_start_ms_ = -1;
  double plant_time_ms_ = 0;
  bool resetting_ = true;
  bool done_ = false;
  uint64_t answered_ = 0;
};

}  // namespace clutch_hil::plant
