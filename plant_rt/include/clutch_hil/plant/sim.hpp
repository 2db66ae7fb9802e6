// The plant as one simulator: the model (model.hpp) integrated by CVODE, the VFS delay
// lines, the sensors, and the bench's test sequence (reset to 1st gear between shifts).
// No I/O and no clock: the shell (plant_rt main) feeds commands, calls step() once per
// tick of simulated time and publishes what it reads back. Deterministic for a seed.
#pragma once
#include <cstdint>
#include <deque>
#include <memory>
#include <random>

#include "clutch_hil/plant/integrator.hpp"
#include "clutch_hil/plant/model.hpp"
#include "clutch_hil/plant/sensors.hpp"

namespace clutch_hil::plant {

enum class SequencePhase : int { kResetting = 0, kDriving = 1, kSettling = 2, kDone = 3 };

struct ShiftTruth {
  int index = 0;            // shift number (sequence index)
  double start_s = -1;      // end of the reset: the controller may shift from here
  double t23_s = -1;        // ONC piston reached x_free (torque capacity gained)
  double t34_s = -1;        // ONC piston reached the plates
  double lockup_s = -1;     // ONC locked (end of the inertia phase)
  // OFG broke away into the speed change (the turbine slower than its 1st-gear speed): the
  // inertia phase's start. A forward slip before it (a flare: the off-going clutch let go
  // before the on-coming one carried the torque) re-locks or reverses, and is not it.
  double ofg_release_s = -1;
  double ofg_first_slip_s = -1;  // OFG first slipped, either way (before ofg_release_s: a flare)
  bool timed_out = false;
  double oil_temperature_c = 80;  // the oil's through this shift (sequence.oil_temperatures)
};

struct SensorReadings {
  double turbine_radps, output_radps, wheel_radps, engine_radps;
  bool turbine_valid, output_valid, wheel_valid;
  double observer_torque_nm;
  bool observer_valid;
  int observer_quality;
  double engine_torque_nm;   // as the engine ECU estimates it
};

class PlantSim {
 public:
  PlantSim(const PlantParams& params, uint64_t seed);
  // VFS commands (Pa) from now on; they reach the valves after the VFS delay.
  void set_command(double onc_pa, double ofg_pa);
  // Advances one tick.
  void step();

  double time_s() const { return t_; }
  int64_t tick() const { return tick_; }
  const State& state() const { return x_; }
  const Modes& modes() const { return modes_; }
  Outputs truth() const;
  const SensorReadings& sensors() const { return sensors_; }
  const ShiftTruth& current_shift() const { return shift_; }
  // Shifts that have ended (appended at each reset), in order.
  const std::vector<ShiftTruth>& finished_shifts() const { return finished_; }
  SequencePhase phase() const { return phase_; }
  int sequence_index() const { return shift_.index; }
  bool done() const { return phase_ == SequencePhase::kDone; }
  int gear_engaged() const;  // 0 neutral, 1, 2, 14 shifting
  double pedal() const;
  IntegratorStats integrator_stats() const { return integ_->stats(); }
  long mode_switches() const { return mode_switches_; }
  const PlantParams& params() const { return p_; }
  double onc_cmd_pa() const { return cmd_onc_; }
  double ofg_cmd_pa() const { return cmd_ofg_; }

 private:
  void reset_vehicle();
  Inputs inputs() const;           // at the end of the current tick
  Inputs inputs_at(double t) const;  // within the current tick
  void update_sensors(const State& before, double t0);

  PlantParams p_;
  std::mt19937_64 rng_;
  std::unique_ptr<CvodeIntegrator> integ_;
  State x_{};
  Modes modes_;
  double t_ = 0;
  int64_t tick_ = 0;
  double cmd_onc_ = 0, cmd_ofg_ = 0;
  std::deque<double> delay_onc_, delay_ofg_;
  size_t delay_ticks_onc_ = 0, delay_ticks_ofg_ = 0;
  std::array<double, 2> hold_onc_{}, hold_ofg_{};  // delayed command at the start / end of the tick
  double tick_start_s_ = 0;
  SpeedSensorState s_turbine_, s_output_, s_wheel_, s_engine_;
  TorqueObserverState observer_;
  SensorReadings sensors_{};
  SequencePhase phase_ = SequencePhase::kResetting;
  double phase_start_s_ = 0;
  ShiftTruth shift_;
  std::vector<ShiftTruth> finished_;
  long mode_switches_ = 0;
};

}  // namespace clutch_hil::plant
