// The plant's continuous dynamics: clutch hydraulics of the on-coming (ONC) and off-going
// (OFG) clutch and the driveline of a power-on 1->2 upshift, as f(t, x, u, p, mode).
// Pure functions: no I/O, no clock, no hidden state. The integrator (integrator.hpp)
// advances the state; mode switches (piston stops, clutch stick/slip) are events found by
// root functions of this file and applied by apply_events().
//
// Hydraulics of each clutch (state p_s, V, x, v):
//   VFS + regulator:   dp_s/dt = (min(u(t - T_vfs), P_line) - p_s) / tau_vfs
//   oil volume:        dV/dt   = Q(p_s - P) - Q_leak(P) - Q_drain(V, x, P)
//   orifice (2.9):     Q = K1(T) dP + K2(T) sqrt(dP) filling, slower draining (ball check)
//   chamber pressure:  P = beta / V_c(x) * softplus(V - V_c(x)),  V_c = V_dead + A (x_max - x)
//                      (so dP/dt = beta/V_c (Q_in - A dx/dt - leak) once the circuit is full,
//                      and P stays ~0 while the drained feed line refills: Region 1)
//   piston (2.4):      m dv/dt = -P A + (F0 - K x) + K_is max(0, x_free - x) - c v,  dx/dt = v
//                      with stops at x_max (rest) and 0 (plates) as modes.
//   clamp force:       K_is (x_free - x) in Region 3;  P A - F0 at the plates (Region 4)
//   torque capacity:   mu(slip) R N F_clamp
// Driveline: engine (map, friction, idle governor) - torque converter - turbine - two-path
// gearbox (OFG: ratio_1, ONC: ratio_2) - compliant output shaft - vehicle with road load.
// Work integrals (engine, converter, clutches, shaft damper, road) are states too, so the
// energy balance can be checked to the integrator's tolerance.
#pragma once
#include <array>
#include <cstddef>

#include "clutch_hil/plant/params.hpp"

namespace clutch_hil::plant {

enum class PistonMode : int { kRest = 0, kMoving = 1, kPlates = 2 };
enum class FrictionMode : int { kSlip = 0, kLocked = 1 };

// A slipping clutch keeps its slip direction in its mode, so its torque (dir * capacity)
// is smooth within the mode; reaching zero slip is an event (lock-up, or a reversal).
struct Modes {
  PistonMode onc_piston = PistonMode::kRest;
  PistonMode ofg_piston = PistonMode::kPlates;
  FrictionMode onc = FrictionMode::kSlip;
  FrictionMode ofg = FrictionMode::kLocked;
  int onc_dir = 1;  // +1: turbine side faster than the output side (slip > 0)
  int ofg_dir = 1;
  bool operator==(const Modes&) const = default;
};

// State vector layout.
namespace ix {
constexpr size_t kOncSupply = 0, kOncVolume = 1, kOncX = 2, kOncV = 3;
constexpr size_t kOfgSupply = 4, kOfgVolume = 5, kOfgX = 6, kOfgV = 7;
constexpr size_t kEngine = 8, kTurbine = 9, kOutput = 10, kTwist = 11, kWheel = 12;
constexpr size_t kWorkEngine = 13, kWorkConverter = 14, kWorkClutch = 15, kWorkDamper = 16, kWorkRoad = 17;
constexpr size_t kSize = 18;
}  // namespace ix
using State = std::array<double, ix::kSize>;

// Inputs held constant over one plant tick.
struct Inputs {
  double onc_cmd_delayed_pa = 0;  // VFS command after the VFS transport delay
  double ofg_cmd_delayed_pa = 0;
  double pedal = 0;               // 0..1
};

// Everything derived from (x, u, p, mode) that outputs and tests need.
struct ClutchOutputs {
  double chamber_pa, supply_pa, flow_m3ps, clamp_n, capacity_nm, torque_nm, slip_radps;
  int region;  // 1 line fill, 2 stroke, 3 isolation spring, 4 locked (piston at the plates)
};
struct Outputs {
  ClutchOutputs onc, ofg;
  double engine_torque_nm, pump_torque_nm, turbine_torque_nm, shaft_torque_nm, road_torque_nm;
  double kinetic_energy_j;  // kinetic energy of the rotating parts and vehicle, plus shaft strain energy
};

// Root functions (fixed count: CVODE keeps them across re-initialisation).
namespace root {
constexpr int kOncPiston = 0;   // stop reached, or force to leave the stop
constexpr int kOncPiston2 = 1;  // second stop (moving mode only)
constexpr int kOncXfree = 2;    // x crosses x_free: t23 as the physics sees it
constexpr int kOfgPiston = 3, kOfgPiston2 = 4;
constexpr int kOncFriction = 5; // slip reaches zero, or locked torque exceeds capacity
constexpr int kOfgFriction = 6;
constexpr int kCount = 7;
}  // namespace root

// dx/dt.
void derivatives(const State& x, const Inputs& u, const PlantParams& p, const Modes& m, State& dxdt);
void root_functions(const State& x, const Inputs& u, const PlantParams& p, const Modes& m,
                    std::array<double, root::kCount>& g);
Outputs outputs(const State& x, const Inputs& u, const PlantParams& p, const Modes& m);

struct EventResult {
  bool changed = false;     // modes or state changed: the integrator must re-initialise
  bool onc_reached_xfree = false;
  bool onc_reached_plates = false;
  bool onc_locked_up = false;
};
// Applies the mode switches of the roots found (rootsfound as CVodeGetRootInfo gives them)
// and makes the state consistent with the new modes (velocities zeroed at stops, locked
// speeds made equal). Pure: new modes and state are returned through the references.
EventResult apply_events(State& x, Modes& m, const Inputs& u, const PlantParams& p, const int* rootsfound);
// Settles modes consistent with a state (after a reset), without an event.
void settle_modes(State& x, Modes& m, const Inputs& u, const PlantParams& p);
// Breaks away a locked clutch that must carry more than its static capacity; true if one
// did. Why, beside the friction roots: a root function that sits within CVODE's zero band
// at a restart (another event at nearly the same instant, e.g. the on-coming piston
// reaching the plates while the off-going clutch is at its limit) is inactive there, and
// when it then moves away from zero negative CVODE reports no crossing: the clutch stayed
// locked carrying 200 N m on no clamp force (traced at 15 % pedal). Checked after every
// event and at every tick's end.
bool release_overloaded_locks(const State& x, Modes& m, const Inputs& u, const PlantParams& p);

// Scales of the states, for the absolute tolerances.
State state_scales(const PlantParams& p);

// Helpers shared with the sequence (initial conditions).
double engine_torque_nm(double pedal, double w_e, const DrivelineParams& d);
double pump_torque_nm(double w_e, double w_t, const DrivelineParams& d);
double chamber_capacity_m3(const ClutchParams& c, double x);
// Oil volume that gives chamber pressure P at piston position x (inverse of the pressure law).
double volume_for_pressure_m3(const ClutchParams& c, double x, double pressure_pa);

}  // namespace clutch_hil::plant
