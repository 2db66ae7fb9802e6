// The controller's side of the bus: receivers (decode, E2E, freshness) for the frames it
// needs, the ControllerInputs built from them, and the TCU_VfsCmd / TCU_Status it sends.
// The same port serves the controller binary (SocketCAN, socketcand) and in-process
// harnesses (memory bus): the controller sees only frames of the DBC.
#pragma once
#include <chrono>
#include <cmath>
#include <cstdint>

#include "clutch_hil/controller/shift_controller.hpp"
#include "clutch_hil/protocol/receiver.hpp"
#include "clutch_hil/protocol/transport.hpp"
#include "clutch_hil_messages.hpp"

namespace clutch_hil::controller {

// Which clock frame ages are judged on. kTransport: the transport's (receive timestamps
// against now; real time, or the memory bus's plant clock in the harness). kPlantPeriods:
// a lockstep plant's time, which stands still while it waits for an answer: each frame is
// stamped with the time of the period it belongs to (TCM_TorqueObs, sent last, closes a
// period), so a plant slower than real time (a loaded machine, an emulated VM) or a replay
// faster than real time is judged as the plant ran, never stale for wall-clock reasons.
enum class PortClock { kTransport, kPlantPeriods };

class ControllerBusPort {
 public:
  explicit ControllerBusPort(protocol::Transport* bus, PortClock clock = PortClock::kTransport);
  // Drains pending frames up to the end of one plant period, waiting up to `wait` for the
  // first; `now_ns` is the processing time on the clock of the frames' timestamps
  // (ignored with kPlantPeriods). Returns the number of TCM_TorqueObs frames accepted.
  int poll(std::chrono::nanoseconds wait, int64_t now_ns);
  ControllerInputs inputs(int64_t now_ns, double t_s) const;
  double plant_time_s() const { return plant_time_ms_ * 1e-3; }
  // The newest period's time on the port's clock, for inputs() with kPlantPeriods.
  int64_t plant_time_ns() const { return static_cast<int64_t>(std::llround(plant_time_ms_ * 1e6)); }
  PortClock clock() const { return clock_; }
  void send_command(const ControllerOutputs& out);
  void send_status(const ControllerOutputs& out, int strategy, int64_t learned_version);
  protocol::RxCounters counters() const;
  uint64_t unknown_frames() const { return unknown_; }
  // The bench's PLANT_Status says the test sequence has ended.
  bool sequence_done() const { return done_; }

 private:
  protocol::Transport* bus_;
  PortClock clock_;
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
