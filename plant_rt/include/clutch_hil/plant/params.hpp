// Parameters of the high-fidelity plant, in SI units, with the defaults of a mid-size
// rear-wheel-drive car with a stepped automatic (1st 4.0, 2nd 2.3) and the sizing of its
// 2nd-gear (on-coming) and 1st-gear (off-going) clutches. Every field can be set per run
// from the plant's config file (config.hpp); validate() names the first inconsistent one.
//
// Clutch geometry follows the thesis (section 2.4.1): x is the piston position, x_max at
// rest, 0 at the friction plates; the isolation spring is engaged for x <= x_free. The
// return-spring force is F0 - K x (F0 is its force at x = 0, so the preload at rest is
// F0 - K x_max); the quasi-static stroke-pressure bounds are (2.6) and (2.7):
//   P_low  = (F0 - K x_max) / A        P_high = (F0 + K_is x_free) / A
#pragma once
#include <string>
#include <vector>

namespace clutch_hil::plant {

struct ClutchParams {
  // Piston and springs
  double area_m2 = 0.008;          // A, piston apply area
  double x_max_m = 2.0e-3;         // stroke at rest
  double x_free_m = 0.6e-3;        // isolation-spring free height
  double k_return_npm = 60.0e3;    // K, return-spring rate
  double f0_n = 920.0;             // F0, return-spring force at x = 0 (thesis convention)
  double k_iso_npm = 1.0e6;        // K_is, isolation-spring rate
  double mass_kg = 0.5;            // piston (with the oil it moves)
  double damping_nspm = 2000.0;    // c, seal friction and oil shear
  // Oil circuit
  double bulk_modulus_pa = 1.5e8;  // effective, with hose compliance and entrained air
  double dead_volume_m3 = 3.0e-5;  // chamber + feed line when the piston is at rest
  double drainable_m3 = 5.0e-6;    // feed-line volume that drains while released
  double drain_time_s = 1.5;       // time constant of that draining (exhaust at ~0 Pa)
  double leak_m3pspa = 1.0e-12;    // seal leak, laminar
  // Orifice between regulator valve and clutch: Q = K1 dP + K2 sqrt(dP) (thesis 2.9)
  // for filling; the ball-check valve makes draining slower. K1 is laminar, so it scales
  // with 1 / viscosity; K2 (turbulent) weakly (Reynolds effect on the discharge coefficient).
  double k1_fill = 1.2e-10;        // m^3/(s Pa) at the reference viscosity
  double k2_fill = 1.2e-7;         // m^3/(s Pa^0.5)
  double k1_drain = 4.0e-11;
  double k2_drain = 3.0e-8;
  double sqrt_transition_pa = 2.0e3;  // regularises sqrt(dP) near dP = 0
  // VFS + regulator valve: command -> supply pressure
  double vfs_delay_s = 0.005;      // transport delay
  double vfs_tau_s = 0.008;        // first-order lag
  // Friction pack
  double mu_static = 0.13;         // at zero slip (lock-up and break-away)
  double mu_slip = 0.12;           // slip friction at zero slip speed...
  double mu_slope = 0.03;          // ...rising by this much at high slip (no stick-slip)
  double mu_slip_ref_radps = 20.0;
  double radius_m = 0.075;         // effective friction radius
  int faces = 6;
};

struct OilParams {
  double temperature_c = 80.0;
  double viscosity_ref_pas = 0.010;   // at 80 degC
  double viscosity_b_k = 3200.0;      // Andrade: mu = mu_ref exp(b (1/T - 1/T_ref))
  double line_pressure_pa = 1.6e6;    // regulated line pressure (limits every VFS)
};

struct DrivelineParams {
  double engine_inertia_kgm2 = 0.20;
  double turbine_inertia_kgm2 = 0.06;
  double output_inertia_kgm2 = 0.05;   // gearbox output side
  double ratio_1 = 4.0;                // 1st gear: through the off-going clutch
  double ratio_2 = 2.3;                // 2nd gear: through the on-coming clutch
  double final_drive = 3.2;
  double shaft_stiffness_nmprad = 1200.0;  // lumped output shaft to wheels, at the output
  double shaft_damping_nmsprad = 12.0;
  double vehicle_mass_kg = 1700.0;
  double wheel_radius_m = 0.33;
  double rolling_coeff = 0.012;
  double drag_area_m2 = 0.70;          // Cd * frontal area
  double air_density_kgpm3 = 1.2;
  double grade = 0.0;                  // road slope, rise over run
  // Torque converter: pump torque = C0 (1 - SR^8) w_e^2; torque ratio from stall to the
  // coupling point (linear), 1 beyond.
  double tc_capacity_nms2 = 3.6e-3;
  double tc_stall_torque_ratio = 2.0;
  double tc_coupling_sr = 0.88;
  // Engine torque map at full pedal (speed rad/s -> N m) and friction
  std::vector<double> engine_map_speed_radps{80, 105, 157, 209, 262, 314, 367, 420, 650};
  std::vector<double> engine_map_torque_nm{110, 180, 230, 260, 280, 300, 295, 270, 150};
  double engine_friction_nm = 12.0;
  double engine_friction_per_radps = 0.03;
  double engine_idle_radps = 78.5;     // idle governor target (750 rpm)
};

struct SensorParams {
  int speed_teeth = 60;                // teeth of the speed-sensor wheels
  double edge_jitter_s = 2.0e-6;       // edge-timing noise (1 sigma)
  double tooth_error = 0.002;          // tooth-spacing error (1 sigma, fraction)
  double observer_tau_s = 0.008;       // torque-observer output filter
  double observer_noise_nm = 4.0;      // white noise on the observer output (1 sigma)
  double observer_settle_s = 0.2;      // valid only after this long since reset
  double engine_torque_bias = 0.03;    // engine-ECU torque estimate error (fraction)
  double engine_torque_noise_nm = 2.0;
};

struct IntegratorParams {
  double rel_tol = 1e-6;
  double abs_tol_scale = 1e-6;         // absolute tolerance, times each state's scale
  double max_step_s = 1e-3;
};

// The bench's test sequence ("driver"): hold the pedal, let the controller upshift, let
// the shift settle, reset the vehicle to 1st gear, repeat.
struct SequenceParams {
  double pedal = 0.25;                 // 0..1
  double start_speed_mps = 5.0;        // vehicle speed at each reset, in 1st gear
  int repetitions = 20;
  double settle_s = 0.6;               // after the on-coming clutch locks up
  double reset_s = 0.2;                // bench reset (SequenceReset = 1)
  double shift_timeout_s = 6.0;        // a reset is forced if no shift completes by then
  // Oil temperature of each repetition, degC, in turn (repetition i runs at entry i mod n);
  // empty: oil.temperature throughout. The bench's stand-in for shifts spread over a
  // warm-up or over the day: the oil is set during the reset, where nothing flows.
  std::vector<double> oil_temperatures_c;
};

struct PlantParams {
  ClutchParams onc;                    // on-coming (2nd gear)
  ClutchParams ofg = default_off_going();
  OilParams oil;
  DrivelineParams driveline;
  SensorParams sensors;
  IntegratorParams integrator;
  SequenceParams sequence;
  double tick_s = 1e-3;                // plant tick (and sensor sampling)
  double frame_period_s = 2e-3;        // period of the 2 ms frames (the control period)

  static ClutchParams default_off_going();
};

// Throws std::invalid_argument naming the first parameter that is out of its physical
// range or inconsistent with another (x_free >= x_max, a negative mass, ...).
void validate(const PlantParams& p);

// The oil temperature of repetition `index` (sequence.oil_temperatures_c), degC.
double oil_temperature_of_repetition_c(const PlantParams& p, int index);

// Quasi-static stroke-pressure bounds of the thesis, (2.6) and (2.7), in Pa.
double stroke_pressure_low_pa(const ClutchParams& c);
double stroke_pressure_high_pa(const ClutchParams& c);
// Oil viscosity at temperature (Andrade), Pa s.
double viscosity_pas(const OilParams& o);

}  // namespace clutch_hil::plant
