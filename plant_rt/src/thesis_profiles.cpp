#include "clutch_hil/plant/thesis_profiles.hpp"

#include <algorithm>
#include <set>

#include <fmt/format.h>

namespace clutch_hil::plant {
namespace {
struct Pt {
  double t, v;
};
double at(const std::vector<Pt>& pts, double t) {
  for (size_t i = 1; i < pts.size(); ++i)
    if (t <= pts[i].t) return pts[i - 1].v + (pts[i].v - pts[i - 1].v) * (t - pts[i - 1].t) / (pts[i].t - pts[i - 1].t);
  return pts.back().v;
}
void shape_points(const ProfileShape& s, std::vector<Pt>& onc, std::vector<Pt>& ofg) {
  const double p_ramp0 = s.p_s_pa + s.s2_paps * (s.t_ramp_s - s.t_boost_s);
  const double p_r = p_ramp0 + 40e3;
  onc = {{0.0, s.p_boost_pa}, {s.t_boost_s - 0.001, s.p_boost_pa}, {s.t_boost_s, s.p_s_pa}, {s.t_ramp_s, p_ramp0},
         {s.t_ramp_s + 0.001, p_r}, {s.t_ramp_s + 0.001 + (s.p_lock_pa - p_r) / s.s3_paps, s.p_lock_pa}, {2.0, s.p_lock_pa}};
  ofg = {{0.0, s.line_pa}, {s.t_release_s - 0.001, s.line_pa}, {s.t_release_s, 350e3}, {s.t_release_s + s.release_s, 0.0}, {2.0, 0.0}};
}
}  // namespace

ProfileShape thesis_shape(ThesisProfile kind, double pedal) {
  ProfileShape s;
  // Calibrated for 25 % pedal; the capacity ramp and lock-up pressure scale with load.
  const double load = std::clamp(pedal / 0.25, 0.3, 3.0);
  s.s3_paps = 900e3 * (0.5 + 0.5 * load);
  s.p_lock_pa = std::min(1500e3, 700e3 + 500e3 * load);
  switch (kind) {
    case ThesisProfile::kBaseline: break;
    case ThesisProfile::kOverBoost: s.t_boost_s = 0.190; break;
    case ThesisProfile::kUnderBoost: s.t_boost_s = 0.040; break;
    case ThesisProfile::kOverStroke: s.p_s_pa = 185e3; break;
    case ThesisProfile::kUnderStroke: s.p_s_pa = 90e3; break;
    case ThesisProfile::kOverBoostUnderStroke: s.t_boost_s = 0.190; s.p_s_pa = 90e3; break;
  }
  return s;
}

Profile make_profile(const ProfileShape& s) {
  std::vector<Pt> onc, ofg;
  shape_points(s, onc, ofg);
  std::set<double> times;
  for (const Pt& p : onc) times.insert(p.t);
  for (const Pt& p : ofg) times.insert(p.t);
  std::vector<ProfilePoint> pts;
  for (double t : times) pts.push_back({t, at(onc, t), at(ofg, t)});
  return Profile(std::move(pts));
}

Profile make_thesis_profile(ThesisProfile kind, double pedal) { return make_profile(thesis_shape(kind, pedal)); }

std::string profile_name(ThesisProfile kind) {
  switch (kind) {
    case ThesisProfile::kBaseline: return "baseline";
    case ThesisProfile::kOverBoost: return "over_boost";
    case ThesisProfile::kUnderBoost: return "under_boost";
    case ThesisProfile::kOverStroke: return "over_stroke";
    case ThesisProfile::kUnderStroke: return "under_stroke";
    case ThesisProfile::kOverBoostUnderStroke: return "over_boost_under_stroke";
  }
  return "?";
}

std::vector<ThesisProfile> all_thesis_profiles() {
  return {ThesisProfile::kBaseline, ThesisProfile::kOverBoost, ThesisProfile::kUnderBoost, ThesisProfile::kOverStroke,
          ThesisProfile::kUnderStroke, ThesisProfile::kOverBoostUnderStroke};
}

std::string profile_csv(const ProfileShape& s, const std::string& comment) {
  std::vector<Pt> onc, ofg;
  shape_points(s, onc, ofg);
  std::set<double> times;
  for (const Pt& p : onc) times.insert(p.t);
  for (const Pt& p : ofg) times.insert(p.t);
  std::string out = fmt::format("# {}\n# ONC: boost {:.0f} kPa for {:.0f} ms, P_s {:.0f} kPa, s2 {:.0f} kPa/s, ramp {:.0f} kPa/s "
                                "from {:.3f} s to {:.0f} kPa; OFG released from {:.3f} s\ntime_s,onc_kpa,ofg_kpa\n",
                                comment, s.p_boost_pa / 1e3, s.t_boost_s * 1e3, s.p_s_pa / 1e3, s.s2_paps / 1e3,
                                s.s3_paps / 1e3, s.t_ramp_s, s.p_lock_pa / 1e3, s.t_release_s);
  for (double t : times) out += fmt::format("{:.3f},{:.1f},{:.1f}\n", t, at(onc, t) / 1e3, at(ofg, t) / 1e3);
  return out;
}

}  // namespace clutch_hil::plant
