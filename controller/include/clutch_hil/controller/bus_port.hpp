// The controller's side of the bus: receivers (decode, E2E, freshness) for the frames it
// needs, the ControllerInputs built from them, and the TCU_VfsCmd / TCU_Status it sends.
// The same port serves the controller binary (SocketCAN, socketcand) and in-process
// harnesses (memory bus): the controller sees only frames of the DBC.
#pragma once
#include <chrono>
#include <cstdint>

#include "clutch_hil/controller/shift_controller.hpp"
#include "clutch_hil/protocol/receiver.hpp"
#include "clutch_hil/protocol/transport.hpp"
#include "clutch_hil_messages.hpp"

namespace clutch_hil::controller {

class ControllerBusPort {
 public:
  explicit ControllerBusPort(protocol::Transport* bus);
  // Drains pending frames, waiting up to `wait` for the first; `now_ns` is the
  // processing time on the clock of the frames' timestamps. Returns the number of
  // TCM_TorqueObs frames accepted (each closes a plant period).
  int poll(std::chrono::nanoseconds wait, int64_t now_ns);
  ControllerInputs inputs(int64_t now_ns, double t_s) const;
  double plant_time_s() const { return plant_time_ms_ * 1e-3; }
  void send_command(const ControllerOutputs& out);
  void send_status(const ControllerOutputs& out, int strategy, int64_t learned_version);
  protocol::RxCounters counters() const;
  uint64_t unknown_frames() const { return unknown_; }
  // The bench's PLANT_Status says the test sequence has ended.
  bool sequence_done() const { return done_; }

 private:
  protocol::Transport* bus_;
  protocol::Receiver<protocol::TcmSpeeds> speeds_;
  protocol::Receiver<protocol::TcmTorqueObs> obs_;
  protocol::Receiver<protocol::EcmEngine> engine_;
  protocol::Receiver<protocol::PlantStatus> status_;
  double plant_time_ms_ = 0;
  uint8_t ctr_cmd_ = 0, ctr_status_ = 0;
  uint64_t unknown_ = 0;
  bool done_ = false;
};

}  // namespace clutch_hil::controller
