// What the plant puts on the bus, as DBC messages, and the VFS command it takes from it.
// Pure mappings between the simulator's readings (SI) and the typed messages (DBC units);
// the process shell only sends and receives them.
#pragma once
#include <cstdint>

#include "clutch_hil/plant/sim.hpp"
#include "clutch_hil_messages.hpp"

namespace clutch_hil::plant {

// Which frames are due at the frame period with index k (period 0 at t = 0).
struct FrameSchedule {
  int engine_every = 5;   // ECM_Engine every 10 ms at a 2 ms period
  int status_every = 10;  // PLANT_Status every 20 ms
};
FrameSchedule make_schedule(const PlantParams& p);

protocol::TcmSpeeds speeds_message(const PlantSim& sim);
protocol::TcmTorqueObs observer_message(const PlantSim& sim);  // carries the plant time
protocol::EcmEngine engine_message(const PlantSim& sim);
protocol::PlantStatus status_message(const PlantSim& sim, int plant_mode);

// PlantSimTime as it goes on the bus (units of 10 us) and the low 20 bits echoed back.
uint64_t plant_time_raw(double t_s);
uint32_t plant_time_echo_raw(double t_s);
uint32_t echo_raw_of(const protocol::TcuVfsCmd& cmd);

}  // namespace clutch_hil::plant
