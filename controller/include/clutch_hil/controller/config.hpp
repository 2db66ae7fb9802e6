// The controller's config file (TOML): sections [model], [shaper], [loops], [detector],
// [schedule], [strategy] and [adapter], every key declared in config.cpp. A plain number
// is SI; a string carries its unit ("20 psi", "45 ms") through the units table (units/),
// as in the plant's config. An unknown key, a wrong type or unit, or an out-of-range value
// is refused naming the file, the line and the key; keys not given keep their defaults.
// Read by the controller binary (--config) and by campaign_run (--config), so a campaign
// runs the calibration the binary would.
#pragma once
#include <string>

#include "clutch_hil/controller/adapter.hpp"
#include "clutch_hil/controller/shift_controller.hpp"

namespace clutch_hil::controller {

// Throws std::runtime_error with "FILE:LINE: what" on any bad entry.
void load_controller_config(const std::string& path, ControllerParams& p, AdapterParams& a);

}  // namespace clutch_hil::controller
