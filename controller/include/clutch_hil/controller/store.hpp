// The learned-state store: what the controller has learned (theta0, theta1, the Jacobian
// estimate) persists across restarts, as a TCU keeps its adaptive tables in non-volatile
// memory.
//
// File: JSON {"schema": "clutch-hil/learned-state", "version": 2, "crc32": "...",
// "state": {...}}, the CRC-32 (zlib) taken over the canonical dump of "state". Version 3
// adds theta0's fourth entry, the Region-2 stroke L2 ("stroke_m"; adapter.hpp): the
// Jacobian is 2 x 4, each row's covariance 4 x 4, the adapter's vectors hold 4. A file of
// version 2 or 1 is still read, with L2 at the calibration's and its Jacobian's column
// learned afresh (the adapter re-initialises the Jacobian from the model at its next update).
// Version 2
// adds the adapter's memory ("adapter": its window of recent shifts, its gain schedule and
// stall bookkeeping): without it a restart cost the adapter its window, and its first
// update after one stepped on a single shift's errors at the full gain, the noise the
// window and the gain schedule are there to average (learning.hpp; LearningTest). A
// version-1 file (no "adapter") is still read: theta0, theta1 and the Jacobian from it, the
// adapter's memory from empty. The Region-3 drive's table is "region3_drive_cells" (per
// cell "oil_c", null for any oil, "trusted", "margin_pa"); files of version 2 written before
// session 15 held its one cell as "region3_drive", "region3_drive_oil_c" and
// "region3_drive_margin_pa", and are read as that cell (a file with both is refused). Writes are
// atomic (temporary file in the same folder, fsync, rename, fsync of the folder): a crash
// leaves the old file or the new one, never half of one. A file that is missing, not
// JSON, foreign, of another version, corrupt or with values out of range is refused with
// a message saying which; the refused file is never modified, and preserve_refused()
// moves it aside (path.refused-N) before the controller writes a fresh one.
#pragma once
#include <Eigen/Dense>
#include <atomic>
#include <condition_variable>
#include <limits>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "clutch_hil/controller/adapter.hpp"
#include "clutch_hil/controller/shaper.hpp"

namespace clutch_hil::controller {

inline constexpr int kLearnedStateVersion = 3;
inline constexpr int kOldestReadableVersion = 1;

// The adapter's state beyond theta0's values and the Jacobian (AdapterState, adapter.hpp).
// u is theta0 relative to `calibration`, kept exactly (k1 / calibration would not
// round-trip to the last bit, and a restart should change nothing the adapter does).
struct AdapterMemory {
  // K1 [m^3/(s Pa)], K2 [m^3/(s Pa^0.5)], F0 [N], L2 [m]; L2 0 in files before version 3
  Theta0 calibration = Theta0::Zero();
  Theta0 u = Theta0::Ones(), u_prev = Theta0::Ones();
  Eigen::Vector2d e_prev{0, 0};          // s
  bool has_prev = false, jacobian_ready = false, f0_identified = false;
  double f0_identified_u = 1;
  int jacobian_updates = 0, updates = 0, stalled = 0, resets = 0, gain_origin = 0;
  double best_error_s = 1e9;
  std::vector<Eigen::Vector2d> pending;  // s
  Eigen::Matrix<int, kTheta0Size, 1> active = Eigen::Matrix<int, kTheta0Size, 1>::Zero();
  std::vector<WindowShift> window;
  bool operator==(const AdapterMemory& o) const;
};

struct LearnedState {
  // theta0 (thesis 3.3): flow coefficients of the fill and the return-spring preload
  double k1 = 0;    // m^3/(s Pa)
  double k2 = 0;    // m^3/(s Pa^0.5)
  double f0_n = 0;  // N
  double stroke_m = 0;  // L2 = x_max - x_free (beyond the thesis); 0: not in the file (version < 3)
  // theta1 (thesis 3.4)
  double eps_s_pa = 0;         // boost-end threshold around the estimated stroke pressure
  double p_s_pa = 0;           // commanded stroke pressure
  double s2_paps = 0;          // stroke slope, Pa/s
  std::vector<double> p_s_samples_pa;  // stroke pressures learned in recent shifts (averaged)
  double boost_cap_s = -1;             // the boost's learned upper limit at 80 degC (-1: none; shaper.hpp)
  std::vector<double> contact_samples_s;  // the detected contacts it comes from, referred to 80 degC
  // The Region-3 drive's table over the oil (Theta1): per cell its oil, trust and margin.
  std::vector<Region3DriveCell> region3_drive_cells;
  // Jacobian estimate (3.18-3.19)
  Theta0Jacobian jacobian = Theta0Jacobian::Zero();
  Theta0Covariance covariance[2] = {Theta0Covariance::Identity(), Theta0Covariance::Identity()};
  int64_t shifts = 0;          // shifts learned from
  int64_t table_version = 0;   // increments at each adaptation (TCU_Status.LearnedVersion)
  std::optional<AdapterMemory> adapter;  // absent in version-1 files
  bool operator==(const LearnedState& o) const;
};

enum class LoadStatus { kOk, kMissing, kUnreadable, kNotJson, kForeign, kWrongVersion, kBadChecksum, kInvalid };
const char* to_string(LoadStatus s);

struct LoadResult {
  LoadStatus status = LoadStatus::kMissing;
  std::string message;  // what was wrong, naming the file
  int version = 0;      // of the file read (kOk)
  std::optional<LearnedState> state;
};

LoadResult load_learned_state(const std::string& path);
// Atomic write; throws std::runtime_error naming the path when it cannot.
void save_learned_state(const std::string& path, const LearnedState& s);
// Renames a refused file to path.refused-N (the first free N) and returns the new name.
std::string preserve_refused(const std::string& path);

// Saves learned states on a thread of its own, so the control loop never waits on the
// file system: the atomic save's fsyncs took 1.8-4.3 ms for the ~65 KB file on this
// bench's disk (the control period is 2 ms), and far longer on flash. Latest wins: a
// state superseded before its turn is not written (each holds everything learned, so
// nothing is lost by skipping it). A failed save is kept as a message for errors(); the
// next state is tried again.
class LearnedStateWriter {
 public:
  explicit LearnedStateWriter(std::string path);
  ~LearnedStateWriter();  // writes what is pending, then stops
  LearnedStateWriter(const LearnedStateWriter&) = delete;
  LearnedStateWriter& operator=(const LearnedStateWriter&) = delete;
  // Hands the state over and returns at once (a move and a notify).
  void submit(LearnedState s);
  // Waits until every state submitted so far is written (or failed).
  void flush();
  // The failures since the last call, oldest first (never blocks on a save; without a
  // failure it takes no lock, so a control loop may ask every tick).
  std::vector<std::string> errors();
  int64_t written() const;  // saves completed
  const std::string& path() const { return path_; }

 private:
  void run();
  const std::string path_;
  mutable std::mutex m_;
  std::condition_variable cv_;
  std::optional<LearnedState> pending_;
  bool busy_ = false, stop_ = false;
  int64_t written_ = 0;
  std::vector<std::string> errors_;
  std::atomic<bool> has_errors_{false};
  std::thread thread_;
};

// The text form (for tests and tools): what save writes, what load parses.
std::string serialize_learned_state(const LearnedState& s);
LoadResult parse_learned_state(const std::string& text, const std::string& source);

}  // namespace clutch_hil::controller
