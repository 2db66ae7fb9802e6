// The plant's configuration file (TOML), parsed into PlantParams.
//
// Every parameter is declared once in a table (config.cpp) with its section, key,
// dimension and field. A value is either a bare number in SI units, or a string with a
// unit of the key's dimension ("2 mm", "1.2 MPa", "80 degC", "25 %"). Unknown sections
// or keys, a unit of the wrong dimension and a value that breaks validate() are errors
// naming the key; nothing is silently ignored.
//
//   [onc]                      [sequence]
//   x_max = "2.2 mm"           pedal = "30 %"
//   k1_fill = 1.1e-10          repetitions = 10
#pragma once
#include <stdexcept>
#include <string>

#include "clutch_hil/plant/params.hpp"

namespace clutch_hil::plant {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Parses TOML text (source names the file in messages) over the defaults.
PlantParams parse_plant_config(const std::string& toml_text, const std::string& source);
PlantParams load_plant_config(const std::string& path);
// The effective configuration as TOML, every key with its SI value and unit: loading it
// again gives the same parameters (each run's folder keeps it).
std::string dump_plant_config(const PlantParams& p);

}  // namespace clutch_hil::plant
