#include "clutch_hil/units/quantity.hpp"

#include <sstream>

#include <fmt/format.h>

namespace clutch_hil::units {
namespace {

struct Unit {
  const char* name;
  Dim dim;
  double factor;  // SI = value * factor
};

// Units accepted in strings. Written out here: no packaged C++ units library parses
// unit strings at run time, and this table is all the bench needs.
constexpr Unit kUnits[] = {
    {"m", Dim::kLength, 1}, {"mm", Dim::kLength, 1e-3}, {"um", Dim::kLength, 1e-6}, {"cm", Dim::kLength, 1e-2},
    {"m2", Dim::kArea, 1}, {"cm2", Dim::kArea, 1e-4}, {"mm2", Dim::kArea, 1e-6},
    {"m3", Dim::kVolume, 1}, {"L", Dim::kVolume, 1e-3}, {"cm3", Dim::kVolume, 1e-6}, {"mm3", Dim::kVolume, 1e-9},
    {"Pa", Dim::kPressure, 1}, {"kPa", Dim::kPressure, 1e3}, {"MPa", Dim::kPressure, 1e6}, {"bar", Dim::kPressure, 1e5},
    {"psi", Dim::kPressure, 6894.757293168},
    {"N", Dim::kForce, 1}, {"kN", Dim::kForce, 1e3},
    {"N/m", Dim::kStiffness, 1}, {"N/mm", Dim::kStiffness, 1e3}, {"kN/m", Dim::kStiffness, 1e3},
    {"kg", Dim::kMass, 1}, {"g", Dim::kMass, 1e-3},
    {"s", Dim::kTime, 1}, {"ms", Dim::kTime, 1e-3}, {"us", Dim::kTime, 1e-6},
    {"N*s/m", Dim::kDamping, 1},
    {"degC", Dim::kTemperature, 1},
    {"m/s", Dim::kSpeed, 1}, {"km/h", Dim::kSpeed, 1 / 3.6},
    {"rad/s", Dim::kAngularSpeed, 1}, {"rpm", Dim::kAngularSpeed, 2 * 3.14159265358979323846 / 60},
    {"N*m", Dim::kTorque, 1}, {"Nm", Dim::kTorque, 1},
    {"kg*m2", Dim::kInertia, 1},
    {"N*m/rad", Dim::kTorsionStiffness, 1}, {"Nm/rad", Dim::kTorsionStiffness, 1},
    {"N*m*s/rad", Dim::kTorsionDamping, 1}, {"Nm*s/rad", Dim::kTorsionDamping, 1},
    {"%", Dim::kFraction, 0.01},
    {"m3/(s*Pa)", Dim::kFlowLaminar, 1},
    {"m3/(s*Pa^0.5)", Dim::kFlowTurbulent, 1},
    {"Pa/s", Dim::kPressureRate, 1}, {"kPa/s", Dim::kPressureRate, 1e3}, {"MPa/s", Dim::kPressureRate, 1e6},
    {"psi/s", Dim::kPressureRate, 6894.757293168},
};

}  // namespace

const char* dim_name(Dim d) {
  switch (d) {
    case Dim::kLength: return "a length (m)";
    case Dim::kArea: return "an area (m2)";
    case Dim::kVolume: return "a volume (m3)";
    case Dim::kPressure: return "a pressure (Pa)";
    case Dim::kForce: return "a force (N)";
    case Dim::kStiffness: return "a stiffness (N/m)";
    case Dim::kMass: return "a mass (kg)";
    case Dim::kTime: return "a time (s)";
    case Dim::kDamping: return "a damping (N*s/m)";
    case Dim::kTemperature: return "a temperature (degC)";
    case Dim::kSpeed: return "a speed (m/s)";
    case Dim::kAngularSpeed: return "an angular speed (rad/s)";
    case Dim::kTorque: return "a torque (N*m)";
    case Dim::kInertia: return "an inertia (kg*m2)";
    case Dim::kTorsionStiffness: return "a torsional stiffness (N*m/rad)";
    case Dim::kTorsionDamping: return "a torsional damping (N*m*s/rad)";
    case Dim::kFraction: return "a fraction (0..1 or %)";
    case Dim::kDimensionless: return "a plain number";
    case Dim::kFlowLaminar: return "a laminar flow coefficient (m3/(s*Pa))";
    case Dim::kFlowTurbulent: return "a turbulent flow coefficient (m3/(s*Pa^0.5))";
    case Dim::kPressureRate: return "a pressure rate (Pa/s)";
    case Dim::kSiOnly: return "a number in SI units";
  }
  return "?";
}

const char* si_unit(Dim d) {
  switch (d) {
    case Dim::kLength: return "m";
    case Dim::kArea: return "m2";
    case Dim::kVolume: return "m3";
    case Dim::kPressure: return "Pa";
    case Dim::kForce: return "N";
    case Dim::kStiffness: return "N/m";
    case Dim::kMass: return "kg";
    case Dim::kTime: return "s";
    case Dim::kDamping: return "N*s/m";
    case Dim::kTemperature: return "degC";
    case Dim::kSpeed: return "m/s";
    case Dim::kAngularSpeed: return "rad/s";
    case Dim::kTorque: return "N*m";
    case Dim::kInertia: return "kg*m2";
    case Dim::kTorsionStiffness: return "N*m/rad";
    case Dim::kTorsionDamping: return "N*m*s/rad";
    case Dim::kFlowLaminar: return "m3/(s*Pa)";
    case Dim::kFlowTurbulent: return "m3/(s*Pa^0.5)";
    case Dim::kPressureRate: return "Pa/s";
    default: return "";
  }
}

double quantity_si(std::string_view text_view, Dim dim, std::string_view key) {
  const std::string text(text_view);
  std::istringstream in(text);
  double value = 0;
  std::string unit, extra;
  if (!(in >> value)) throw QuantityError(fmt::format("{} = \"{}\" does not start with a number", key, text));
  in >> unit >> extra;
  if (!extra.empty()) throw QuantityError(fmt::format("{} = \"{}\": write one unit, as \"2 mm\"", key, text));
  if (unit.empty()) return value;
  for (const Unit& u : kUnits) {
    if (unit != u.name) continue;
    if (u.dim != dim)
      throw QuantityError(fmt::format("{} = \"{}\": '{}' is {}, but {} is {}", key, text, unit, dim_name(u.dim), key, dim_name(dim)));
    return value * u.factor;
  }
  throw QuantityError(fmt::format("{} = \"{}\": unknown unit '{}' (expected {})", key, text, unit, dim_name(dim)));
}

}  // namespace clutch_hil::units
