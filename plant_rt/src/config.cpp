#include "clutch_hil/plant/config.hpp"

#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <variant>
#include <vector>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "clutch_hil/units/quantity.hpp"

namespace clutch_hil::plant {
namespace {

using units::Dim;
using units::si_unit;

using Target = std::variant<double*, int*, std::vector<double>*>;
struct Key {
  std::string section, key;
  Dim dim;
  Target target;
  const char* si_comment = nullptr;  // for kSiOnly: the SI unit spelled out
};

std::vector<Key> table(PlantParams& p) {
  std::vector<Key> t;
  auto clutch = [&](const std::string& s, ClutchParams& c) {
    t.push_back({s, "area", Dim::kArea, &c.area_m2});
    t.push_back({s, "x_max", Dim::kLength, &c.x_max_m});
    t.push_back({s, "x_free", Dim::kLength, &c.x_free_m});
    t.push_back({s, "k_return", Dim::kStiffness, &c.k_return_npm});
    t.push_back({s, "f0", Dim::kForce, &c.f0_n});
    t.push_back({s, "k_iso", Dim::kStiffness, &c.k_iso_npm});
    t.push_back({s, "mass", Dim::kMass, &c.mass_kg});
    t.push_back({s, "damping", Dim::kDamping, &c.damping_nspm});
    t.push_back({s, "bulk_modulus", Dim::kPressure, &c.bulk_modulus_pa});
    t.push_back({s, "dead_volume", Dim::kVolume, &c.dead_volume_m3});
    t.push_back({s, "drainable_volume", Dim::kVolume, &c.drainable_m3});
    t.push_back({s, "drain_time", Dim::kTime, &c.drain_time_s});
    t.push_back({s, "leak", Dim::kSiOnly, &c.leak_m3pspa, "m3/(s*Pa)"});
    t.push_back({s, "k1_fill", Dim::kSiOnly, &c.k1_fill, "m3/(s*Pa)"});
    t.push_back({s, "k2_fill", Dim::kSiOnly, &c.k2_fill, "m3/(s*Pa^0.5)"});
    t.push_back({s, "k1_drain", Dim::kSiOnly, &c.k1_drain, "m3/(s*Pa)"});
    t.push_back({s, "k2_drain", Dim::kSiOnly, &c.k2_drain, "m3/(s*Pa^0.5)"});
    t.push_back({s, "sqrt_transition", Dim::kPressure, &c.sqrt_transition_pa});
    t.push_back({s, "vfs_delay", Dim::kTime, &c.vfs_delay_s});
    t.push_back({s, "vfs_tau", Dim::kTime, &c.vfs_tau_s});
    t.push_back({s, "mu_static", Dim::kDimensionless, &c.mu_static});
    t.push_back({s, "mu_slip", Dim::kDimensionless, &c.mu_slip});
    t.push_back({s, "mu_slope", Dim::kDimensionless, &c.mu_slope});
    t.push_back({s, "mu_slip_ref", Dim::kAngularSpeed, &c.mu_slip_ref_radps});
    t.push_back({s, "radius", Dim::kLength, &c.radius_m});
    t.push_back({s, "faces", Dim::kDimensionless, &c.faces});
  };
  clutch("onc", p.onc);
  clutch("ofg", p.ofg);
  t.push_back({"oil", "temperature", Dim::kTemperature, &p.oil.temperature_c});
  t.push_back({"oil", "viscosity_ref", Dim::kSiOnly, &p.oil.viscosity_ref_pas, "Pa*s"});
  t.push_back({"oil", "viscosity_b", Dim::kSiOnly, &p.oil.viscosity_b_k, "K"});
  t.push_back({"oil", "line_pressure", Dim::kPressure, &p.oil.line_pressure_pa});
  DrivelineParams& d = p.driveline;
  const std::string dl = "driveline";
  t.push_back({dl, "engine_inertia", Dim::kInertia, &d.engine_inertia_kgm2});
  t.push_back({dl, "turbine_inertia", Dim::kInertia, &d.turbine_inertia_kgm2});
  t.push_back({dl, "output_inertia", Dim::kInertia, &d.output_inertia_kgm2});
  t.push_back({dl, "ratio_1", Dim::kDimensionless, &d.ratio_1});
  t.push_back({dl, "ratio_2", Dim::kDimensionless, &d.ratio_2});
  t.push_back({dl, "final_drive", Dim::kDimensionless, &d.final_drive});
  t.push_back({dl, "shaft_stiffness", Dim::kTorsionStiffness, &d.shaft_stiffness_nmprad});
  t.push_back({dl, "shaft_damping", Dim::kTorsionDamping, &d.shaft_damping_nmsprad});
  t.push_back({dl, "vehicle_mass", Dim::kMass, &d.vehicle_mass_kg});
  t.push_back({dl, "wheel_radius", Dim::kLength, &d.wheel_radius_m});
  t.push_back({dl, "rolling_coeff", Dim::kDimensionless, &d.rolling_coeff});
  t.push_back({dl, "drag_area", Dim::kArea, &d.drag_area_m2});
  t.push_back({dl, "air_density", Dim::kSiOnly, &d.air_density_kgpm3, "kg/m3"});
  t.push_back({dl, "grade", Dim::kFraction, &d.grade});
  t.push_back({dl, "tc_capacity", Dim::kSiOnly, &d.tc_capacity_nms2, "N*m*s2"});
  t.push_back({dl, "tc_stall_torque_ratio", Dim::kDimensionless, &d.tc_stall_torque_ratio});
  t.push_back({dl, "tc_coupling_sr", Dim::kDimensionless, &d.tc_coupling_sr});
  t.push_back({dl, "engine_map_speed", Dim::kAngularSpeed, &d.engine_map_speed_radps});
  t.push_back({dl, "engine_map_torque", Dim::kTorque, &d.engine_map_torque_nm});
  t.push_back({dl, "engine_friction", Dim::kTorque, &d.engine_friction_nm});
  t.push_back({dl, "engine_friction_per_speed", Dim::kSiOnly, &d.engine_friction_per_radps, "N*m*s/rad"});
  t.push_back({dl, "engine_idle", Dim::kAngularSpeed, &d.engine_idle_radps});
  SensorParams& s = p.sensors;
  t.push_back({"sensors", "speed_teeth", Dim::kDimensionless, &s.speed_teeth});
  t.push_back({"sensors", "edge_jitter", Dim::kTime, &s.edge_jitter_s});
  t.push_back({"sensors", "tooth_error", Dim::kFraction, &s.tooth_error});
  t.push_back({"sensors", "observer_tau", Dim::kTime, &s.observer_tau_s});
  t.push_back({"sensors", "observer_noise", Dim::kTorque, &s.observer_noise_nm});
  t.push_back({"sensors", "observer_settle", Dim::kTime, &s.observer_settle_s});
  t.push_back({"sensors", "engine_torque_bias", Dim::kFraction, &s.engine_torque_bias});
  t.push_back({"sensors", "engine_torque_noise", Dim::kTorque, &s.engine_torque_noise_nm});
  t.push_back({"integrator", "rel_tol", Dim::kDimensionless, &p.integrator.rel_tol});
  t.push_back({"integrator", "abs_tol_scale", Dim::kDimensionless, &p.integrator.abs_tol_scale});
  t.push_back({"integrator", "max_step", Dim::kTime, &p.integrator.max_step_s});
  SequenceParams& q = p.sequence;
  t.push_back({"sequence", "pedal", Dim::kFraction, &q.pedal});
  t.push_back({"sequence", "start_speed", Dim::kSpeed, &q.start_speed_mps});
  t.push_back({"sequence", "repetitions", Dim::kDimensionless, &q.repetitions});
  t.push_back({"sequence", "settle", Dim::kTime, &q.settle_s});
  t.push_back({"sequence", "reset", Dim::kTime, &q.reset_s});
  t.push_back({"sequence", "shift_timeout", Dim::kTime, &q.shift_timeout_s});
  t.push_back({"sequence", "oil_temperatures", Dim::kTemperature, &q.oil_temperatures_c});
  t.push_back({"plant", "tick", Dim::kTime, &p.tick_s});
  t.push_back({"plant", "frame_period", Dim::kTime, &p.frame_period_s});
  return t;
}

double to_si(const toml::node& node, const Key& k, const std::string& where) {
  if (auto v = node.value<double>()) return *v;
  auto str = node.value<std::string>();
  if (!str) throw ConfigError(fmt::format("{}: {}.{} must be a number or a \"value unit\" string", where, k.section, k.key));
  const std::string name = k.section + "." + k.key;
  if (k.dim == Dim::kSiOnly) {
    std::istringstream in(*str);
    double value = 0;
    std::string unit;
    if ((in >> value) && (in >> unit))
      throw ConfigError(fmt::format("{}: {} takes no unit: give a plain number in {}", where, name, k.si_comment));
  }
  try {
    return units::quantity_si(*str, k.dim, name);
  } catch (const units::QuantityError& e) {
    throw ConfigError(fmt::format("{}: {}", where, e.what()));
  }
}

void assign(const toml::node& node, const Key& k, const std::string& where) {
  if (auto* d = std::get_if<double*>(&k.target)) {
    const double v = to_si(node, k, where);
    if (!std::isfinite(v)) throw ConfigError(fmt::format("{}: {}.{} is not a finite number", where, k.section, k.key));
    **d = v;
  } else if (auto* i = std::get_if<int*>(&k.target)) {
    auto v = node.value<int64_t>();
    if (!v || !node.is_integer()) throw ConfigError(fmt::format("{}: {}.{} must be an integer", where, k.section, k.key));
    **i = static_cast<int>(*v);
  } else {
    auto* vec = std::get<std::vector<double>*>(k.target);
    const toml::array* arr = node.as_array();
    if (!arr) throw ConfigError(fmt::format("{}: {}.{} must be an array", where, k.section, k.key));
    std::vector<double> out;
    for (const auto& el : *arr) out.push_back(to_si(el, k, where));
    *vec = out;
  }
}

}  // namespace

PlantParams parse_plant_config(const std::string& text, const std::string& source) {
  PlantParams p;
  toml::table root;
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    const auto& b = e.source().begin;
    throw ConfigError(fmt::format("{}:{}:{}: {}", source, b.line, b.column, e.description()));
  }
  auto keys = table(p);
  std::map<std::string, const Key*> by_name;
  for (const Key& k : keys) by_name[k.section + "." + k.key] = &k;
  for (const auto& [section, node] : root) {
    const toml::table* tbl = node.as_table();
    if (!tbl) throw ConfigError(fmt::format("{}: top-level key '{}' must be a [section]", source, section.str()));
    for (const auto& [key, value] : *tbl) {
      const std::string name = std::string(section.str()) + "." + std::string(key.str());
      auto it = by_name.find(name);
      if (it == by_name.end()) {
        const auto line = value.source().begin.line;
        throw ConfigError(fmt::format("{}:{}: unknown key '{}'", source, line, name));
      }
      assign(value, *it->second, fmt::format("{}:{}", source, value.source().begin.line));
    }
  }
  try {
    validate(p);
  } catch (const std::invalid_argument& e) {
    throw ConfigError(fmt::format("{}: {}", source, e.what()));
  }
  return p;
}

PlantParams load_plant_config(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(fmt::format("cannot read config file '{}'", path));
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_plant_config(ss.str(), path);
}

std::string dump_plant_config(const PlantParams& params) {
  PlantParams p = params;
  auto keys = table(p);
  std::string out = "# clutch-hil plant_rt effective configuration (SI units)\n";
  std::string section;
  for (const Key& k : keys) {
    if (k.section != section) {
      section = k.section;
      out += fmt::format("\n[{}]\n", section);
    }
    std::string unit = k.dim == Dim::kSiOnly ? k.si_comment : si_unit(k.dim);
    std::string value;
    if (auto* d = std::get_if<double*>(&k.target)) value = fmt::format("{}", **d);
    else if (auto* i = std::get_if<int*>(&k.target)) value = std::to_string(**i);
    else {
      const auto& v = *std::get<std::vector<double>*>(k.target);
      value = "[";
      for (size_t j = 0; j < v.size(); ++j) value += fmt::format("{}{}", j ? ", " : "", v[j]);
      value += "]";
    }
    // TOML needs a decimal point or exponent for a float: fmt may print "2".
    if (std::holds_alternative<double*>(k.target) && value.find_first_of(".eEn") == std::string::npos) value += ".0";
    out += unit.empty() ? fmt::format("{} = {}\n", k.key, value) : fmt::format("{} = {}  # {}\n", k.key, value, unit);
  }
  return out;
}

}  // namespace clutch_hil::plant
