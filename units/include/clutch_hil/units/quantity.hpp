// Physical quantities in configuration files: "value unit" strings (or plain SI numbers)
// turned into SI, with the dimension each key expects checked. Shared by the plant's and
// the controller's configs, so a calibration engineer writes "20 psi" or "45 ms" in
// either, and SI is all the code inside sees.
#pragma once
#include <stdexcept>
#include <string>
#include <string_view>

namespace clutch_hil::units {

enum class Dim {
  kLength, kArea, kVolume, kPressure, kForce, kStiffness, kMass, kTime, kDamping, kTemperature, kSpeed,
  kAngularSpeed, kTorque, kInertia, kTorsionStiffness, kTorsionDamping, kFraction, kDimensionless,
  kFlowLaminar,    // m^3/(s Pa): the orifice's K1
  kFlowTurbulent,  // m^3/(s Pa^0.5): the orifice's K2
  kPressureRate,   // Pa/s
  kSiOnly
};

// "a pressure (Pa)" and "Pa", for messages and for writing effective configs.
const char* dim_name(Dim d);
const char* si_unit(Dim d);

struct QuantityError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// "2 mm" -> 0.002 for a length; a bare "2" is taken as SI. `key` names the setting in
// the message of the QuantityError thrown for a missing number, an unknown unit, a unit of
// another dimension, or trailing words.
double quantity_si(std::string_view text, Dim dim, std::string_view key);

}  // namespace clutch_hil::units
