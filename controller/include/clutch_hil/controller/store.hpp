// The learned-state store: what the controller has learned (theta0, theta1, the Jacobian
// estimate) persists across restarts, as a TCU keeps its adaptive tables in non-volatile
// memory.
//
// File: JSON {"schema": "clutch-hil/learned-state", "version": 1, "crc32": "...",
// "state": {...}}, the CRC-32 (zlib) taken over the canonical dump of "state". Writes are
// atomic (temporary file in the same folder, fsync, rename, fsync of the folder): a crash
// leaves the old file or the new one, never half of one. A file that is missing, not
// JSON, foreign, of another version, corrupt or with values out of range is refused with
// a message saying which; the refused file is never modified, and preserve_refused()
// moves it aside (path.refused-N) before the controller writes a fresh one.
#pragma once
#include <Eigen/Dense>
#include <optional>
#include <string>
#include <vector>

namespace clutch_hil::controller {

inline constexpr int kLearnedStateVersion = 1;

struct LearnedState {
  // theta0 (thesis 3.3): flow coefficients of the fill and the return-spring preload
  double k1 = 0;    // m^3/(s Pa)
  double k2 = 0;    // m^3/(s Pa^0.5)
  double f0_n = 0;  // N
  // theta1 (thesis 3.4)
  double eps_s_pa = 0;         // boost-end threshold around the estimated stroke pressure
  double p_s_pa = 0;           // commanded stroke pressure
  double s2_paps = 0;          // stroke slope, Pa/s
  std::vector<double> p_s_samples_pa;  // stroke pressures learned in recent shifts (averaged)
  // Jacobian estimate (3.18-3.19)
  Eigen::Matrix<double, 2, 3> jacobian = Eigen::Matrix<double, 2, 3>::Zero();
  Eigen::Matrix3d covariance[2] = {Eigen::Matrix3d::Identity(), Eigen::Matrix3d::Identity()};
  int64_t shifts = 0;          // shifts learned from
  int64_t table_version = 0;   // increments at each adaptation (TCU_Status.LearnedVersion)
  bool operator==(const LearnedState& o) const;
};

enum class LoadStatus { kOk, kMissing, kUnreadable, kNotJson, kForeign, kWrongVersion, kBadChecksum, kInvalid };
const char* to_string(LoadStatus s);

struct LoadResult {
  LoadStatus status = LoadStatus::kMissing;
  std::string message;  // what was wrong, naming the file
  std::optional<LearnedState> state;
};

LoadResult load_learned_state(const std::string& path);
// Atomic write; throws std::runtime_error naming the path when it cannot.
void save_learned_state(const std::string& path, const LearnedState& s);
// Renames a refused file to path.refused-N (the first free N) and returns the new name.
std::string preserve_refused(const std::string& path);

// The text form (for tests and tools): what save writes, what load parses.
std::string serialize_learned_state(const LearnedState& s);
LoadResult parse_learned_state(const std::string& text, const std::string& source);

}  // namespace clutch_hil::controller
