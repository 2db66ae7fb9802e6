// Open-loop pressure-command profiles (for model validation and tests): a CSV file with a
// header line and columns time_s, onc_kpa, ofg_kpa; time is from the start of each shift
// (the end of the bench reset). Linear between points, held after the last one.
#pragma once
#include <stdexcept>
#include <string>
#include <vector>

namespace clutch_hil::plant {

struct ProfilePoint {
  double t_s, onc_pa, ofg_pa;
};

class Profile {
 public:
  // Throws std::runtime_error naming the file and line of a bad row.
  static Profile load(const std::string& path);
  static Profile parse(const std::string& text, const std::string& source);
  explicit Profile(std::vector<ProfilePoint> points);
  // Commands (Pa) at time t_s since the shift started.
  ProfilePoint at(double t_s) const;
  double duration_s() const { return points_.back().t_s; }

 private:
  std::vector<ProfilePoint> points_;
};

}  // namespace clutch_hil::plant
