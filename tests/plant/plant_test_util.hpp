// Helpers of the plant tests: run one shift of the real simulator under an open-loop
// profile and collect the figures the thesis uses to describe a shift.
#pragma once
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "clutch_hil/plant/profile.hpp"
#include "clutch_hil/plant/sim.hpp"

namespace clutch_hil::plant::testing {

struct Sample {
  double t_s;  // since the shift started
  double onc_pa, onc_cmd_pa, onc_x_m, turbine_radps, output_radps, shaft_nm, kinetic_j, onc_capacity_nm;
  State x;
  int region;
};

struct ShiftRun {
  ShiftTruth truth;
  std::vector<Sample> samples;
  double peak_torque_nm = 0;      // output shaft, during the shift
  double base_torque_nm = 0;      // output shaft just before the shift
  double flare_radps = 0;         // turbine above its 1st-gear speed
  double shift_time_s = -1;       // start to ONC lock-up
  double fill_time_s = -1;        // start to t23
  double disturbance_nm = 0;      // largest departure of output torque from its pre-shift value before the OFG release
  double capacity_50nm_s = -1;    // when the ONC first carries 50 N m of capacity
  double capacity_rate_nmps = 0;  // ONC capacity growth over the 40 ms after it reaches 10 N m
  long mode_switches = 0;
};

inline std::string profile_path(const std::string& name) { return std::string(CLUTCH_HIL_SOURCE_DIR) + "/plant_rt/profiles/" + name; }

// Plays `profile` open loop from the start of every shift of the sequence (the on-coming
// clutch gets no command while the bench resets) until it ends; on_tick() after each tick.
template <class OnTick>
void play_profile(PlantSim& sim, const Profile& profile, OnTick&& on_tick) {
  while (!sim.done()) {
    const bool resetting = sim.phase() == SequencePhase::kResetting;
    const double since = resetting ? 0.0 : sim.time_s() - sim.current_shift().start_s;
    const auto pt = profile.at(since);
    sim.set_command(resetting ? 0.0 : pt.onc_pa, pt.ofg_pa);
    sim.step();
    on_tick();
  }
}

// Runs the first shift of a sequence under `profile` and returns its figures.
// release_s: when the profile starts releasing the off-going clutch (end of the window in
// which the output-torque disturbance of the fill is measured).
inline ShiftRun run_shift(PlantParams p, const Profile& profile, double after_lockup_s = 0.3, double release_s = 0.24) {
  p.sequence.repetitions = 1;
  p.sequence.settle_s = after_lockup_s;
  PlantSim sim(p, 7);
  ShiftRun r;
  play_profile(sim, profile, [&] {
    if (sim.phase() == SequencePhase::kResetting || sim.done()) return;
    const Outputs o = sim.truth();
    const State& x = sim.state();
    Sample s{sim.time_s() - sim.current_shift().start_s, o.onc.chamber_pa, sim.onc_cmd_pa(), x[ix::kOncX],
             x[ix::kTurbine], x[ix::kOutput], o.shaft_torque_nm, o.kinetic_energy_j, o.onc.capacity_nm, x, o.onc.region};
    r.samples.push_back(s);
  });
  r.truth = sim.finished_shifts().at(0);
  r.mode_switches = sim.mode_switches();
  const double lock = r.truth.lockup_s < 0 ? 1e9 : r.truth.lockup_s - r.truth.start_s;
  r.base_torque_nm = r.samples.front().shaft_nm;
  const double r1 = p.driveline.ratio_1;
  for (const Sample& s : r.samples) {
    if (s.t_s <= lock + 0.05) r.peak_torque_nm = std::max(r.peak_torque_nm, s.shaft_nm);
    r.flare_radps = std::max(r.flare_radps, s.turbine_radps - r1 * s.output_radps);
  }
  double t10 = -1, c10 = 0;
  for (const Sample& s : r.samples) {
    if (s.t_s < release_s) r.disturbance_nm = std::max(r.disturbance_nm, std::abs(s.shaft_nm - r.base_torque_nm));
    if (r.capacity_50nm_s < 0 && s.onc_capacity_nm >= 50) r.capacity_50nm_s = s.t_s;
    if (t10 < 0 && s.onc_capacity_nm >= 10) { t10 = s.t_s; c10 = s.onc_capacity_nm; }
    if (t10 >= 0 && std::abs(s.t_s - (t10 + 0.040)) < 0.5e-3) r.capacity_rate_nmps = (s.onc_capacity_nm - c10) / 0.040;
  }
  r.shift_time_s = r.truth.lockup_s < 0 ? -1 : lock;
  r.fill_time_s = r.truth.t23_s < 0 ? -1 : r.truth.t23_s - r.truth.start_s;
  return r;
}

}  // namespace clutch_hil::plant::testing
