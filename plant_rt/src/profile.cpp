#include "clutch_hil/plant/profile.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include <fmt/format.h>

namespace clutch_hil::plant {

Profile::Profile(std::vector<ProfilePoint> points) : points_(std::move(points)) {
  if (points_.empty()) throw std::runtime_error("profile has no points");
}

Profile Profile::parse(const std::string& text, const std::string& source) {
  std::istringstream in(text);
  std::string line;
  int lineno = 0;
  std::vector<ProfilePoint> pts;
  bool header = false;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line[0] == '#') continue;
    if (!header) {
      if (line.rfind("time_s,onc_kpa,ofg_kpa", 0) != 0)
        throw std::runtime_error(fmt::format("{}:{}: header must be 'time_s,onc_kpa,ofg_kpa'", source, lineno));
      header = true;
      continue;
    }
    std::istringstream row(line);
    std::string a, b, c;
    if (!std::getline(row, a, ',') || !std::getline(row, b, ',') || !std::getline(row, c))
      throw std::runtime_error(fmt::format("{}:{}: expected three comma-separated numbers", source, lineno));
    ProfilePoint p{};
    try {
      size_t ia, ib, ic;
      p.t_s = std::stod(a, &ia);
      p.onc_pa = std::stod(b, &ib) * 1e3;
      p.ofg_pa = std::stod(c, &ic) * 1e3;
    } catch (const std::exception&) {
      throw std::runtime_error(fmt::format("{}:{}: not a number in '{}'", source, lineno, line));
    }
    if (!std::isfinite(p.t_s) || !std::isfinite(p.onc_pa) || !std::isfinite(p.ofg_pa) || p.onc_pa < 0 || p.ofg_pa < 0)
      throw std::runtime_error(fmt::format("{}:{}: values must be finite, pressures >= 0", source, lineno));
    if (!pts.empty() && p.t_s <= pts.back().t_s)
      throw std::runtime_error(fmt::format("{}:{}: time must increase ({} after {})", source, lineno, p.t_s, pts.back().t_s));
    pts.push_back(p);
  }
  if (pts.empty()) throw std::runtime_error(fmt::format("{}: no profile rows", source));
  return Profile(std::move(pts));
}

Profile Profile::load(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(fmt::format("cannot read profile '{}'", path));
  std::stringstream ss;
  ss << in.rdbuf();
  return parse(ss.str(), path);
}

ProfilePoint Profile::at(double t) const {
  if (t <= points_.front().t_s) return {t, points_.front().onc_pa, points_.front().ofg_pa};
  if (t >= points_.back().t_s) return {t, points_.back().onc_pa, points_.back().ofg_pa};
  auto it = std::upper_bound(points_.begin(), points_.end(), t, [](double v, const ProfilePoint& p) { return v < p.t_s; });
  const ProfilePoint& b = *it;
  const ProfilePoint& a = *(it - 1);
  const double w = (t - a.t_s) / (b.t_s - a.t_s);
  return {t, a.onc_pa + w * (b.onc_pa - a.onc_pa), a.ofg_pa + w * (b.ofg_pa - a.ofg_pa)};
}

}  // namespace clutch_hil::plant
