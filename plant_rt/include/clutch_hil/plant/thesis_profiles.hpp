// The open-loop command profiles of the thesis's section 2.5, as functions of the pedal:
// boost at P_boost for t_boost, stroke pressure P_s with slope s2 until t_ramp (when the
// open-loop strategy believes torque capacity is gained), then the capacity ramp s3 to
// the lock-up pressure; the off-going clutch released by a ramp from t_release. Higher
// pedal: more torque to carry, so a steeper ramp to a higher lock-up pressure.
// The CSV files in plant_rt/profiles are written from these by `plant_profiles`.
#pragma once
#include <string>
#include <vector>

#include "clutch_hil/plant/profile.hpp"

namespace clutch_hil::plant {

enum class ThesisProfile { kBaseline, kOverBoost, kUnderBoost, kOverStroke, kUnderStroke, kOverBoostUnderStroke };

struct ProfileShape {
  double t_boost_s = 0.100, p_boost_pa = 600e3, p_s_pa = 140e3, s2_paps = 100e3, t_ramp_s = 0.30;
  double s3_paps = 900e3, p_lock_pa = 1200e3, t_release_s = 0.24, release_s = 0.12, line_pa = 1600e3;
};

ProfileShape thesis_shape(ThesisProfile kind, double pedal);
Profile make_profile(const ProfileShape& shape);
Profile make_thesis_profile(ThesisProfile kind, double pedal);
std::string profile_name(ThesisProfile kind);
std::string profile_csv(const ProfileShape& shape, const std::string& comment);
std::vector<ThesisProfile> all_thesis_profiles();

}  // namespace clutch_hil::plant
