#include "clutch_hil/controller/store.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace clutch_hil::controller {
namespace {
using nlohmann::json;
constexpr const char* kSchema = "clutch-hil/learned-state";

json matrix(const Eigen::MatrixXd& m) {
  json rows = json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    json row = json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    rows.push_back(row);
  }
  return rows;
}

template <typename M>
void read_matrix(const json& j, M& m, const char* name) {
  if (!j.is_array() || static_cast<Eigen::Index>(j.size()) != m.rows())
    throw std::invalid_argument(fmt::format("'{}' must be a {}x{} matrix", name, m.rows(), m.cols()));
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    const json& row = j[static_cast<size_t>(r)];
    if (!row.is_array() || static_cast<Eigen::Index>(row.size()) != m.cols())
      throw std::invalid_argument(fmt::format("'{}' must be a {}x{} matrix", name, m.rows(), m.cols()));
    for (Eigen::Index c = 0; c < m.cols(); ++c) m(r, c) = row[static_cast<size_t>(c)].get<double>();
  }
  if (!m.allFinite()) throw std::invalid_argument(fmt::format("'{}' has a non-finite entry", name));
}

double positive(const json& st, const char* key) {
  const double v = st.at(key).get<double>();
  if (!std::isfinite(v) || v <= 0) throw std::invalid_argument(fmt::format("'{}' must be positive (got {})", key, v));
  return v;
}

// The adapter's block: every key is named in full in the messages ("adapter.window[3].dt_s").
struct Block {
  const json& j;
  std::string where;
  const json& at(const std::string& key) const {
    if (!j.contains(key)) throw std::invalid_argument(fmt::format("'{}.{}' is missing", where, key));
    return j.at(key);
  }
  std::string name(const std::string& key) const { return where + "." + key; }
  double finite(const std::string& key) const {
    const json& v = at(key);
    if (!v.is_number() || !std::isfinite(v.get<double>()))
      throw std::invalid_argument(fmt::format("'{}' must be a finite number", name(key)));
    return v.get<double>();
  }
  int count(const std::string& key) const {
    const json& v = at(key);
    if (!v.is_number_integer() || v.get<int64_t>() < 0 || v.get<int64_t>() > 1000000000)
      throw std::invalid_argument(fmt::format("'{}' must be a count (an integer >= 0)", name(key)));
    return v.get<int>();
  }
  bool flag(const std::string& key) const {
    const json& v = at(key);
    if (!v.is_boolean()) throw std::invalid_argument(fmt::format("'{}' must be true or false", name(key)));
    return v.get<bool>();
  }
  template <int N>
  Eigen::Matrix<double, N, 1> vec(const std::string& key) const;
  const json& array(const std::string& key, size_t max) const {
    const json& v = at(key);
    if (!v.is_array() || v.size() > max)
      throw std::invalid_argument(fmt::format("'{}' must be a list of at most {} entries", name(key), max));
    return v;
  }
};

template <int N>
Eigen::Matrix<double, N, 1> vec_of(const json& v, const std::string& name) {
  if (!v.is_array() || v.size() != N) throw std::invalid_argument(fmt::format("'{}' must hold {} numbers", name, N));
  Eigen::Matrix<double, N, 1> out;
  for (int i = 0; i < N; ++i) {
    if (!v[static_cast<size_t>(i)].is_number()) throw std::invalid_argument(fmt::format("'{}' must hold {} numbers", name, N));
    out[i] = v[static_cast<size_t>(i)].get<double>();
  }
  if (!out.allFinite()) throw std::invalid_argument(fmt::format("'{}' has a non-finite entry", name));
  return out;
}

template <int N>
Eigen::Matrix<double, N, 1> Block::vec(const std::string& key) const {
  return vec_of<N>(at(key), name(key));
}

template <int N>
json vec_json(const Eigen::Matrix<double, N, 1>& v) {
  json a = json::array();
  for (int i = 0; i < N; ++i) a.push_back(v[i]);
  return a;
}

// Bounds on what a sane writer produces: the window holds a few shifts of a few thousand
// commands; more means a foreign or damaged file, refused before it is allocated and
// re-run by the adapter on every update.
constexpr size_t kMaxWindow = 256, kMaxCommands = 100000, kMaxPending = 256;
constexpr double kMaxCommandPa = 1e8;

// theta0's vectors: 4 entries from version 3 on, 3 before it (the fourth is then `fill`).
Theta0 theta0_of(const Block& b, const std::string& key, int version, double fill) {
  if (version >= 3) return b.vec<kTheta0Size>(key);
  Theta0 v;
  v << b.vec<3>(key), fill;
  return v;
}

json adapter_json(const AdapterMemory& m) {
  json pending = json::array();
  for (const auto& e : m.pending) pending.push_back(vec_json<2>(e));
  json window = json::array();
  for (const auto& w : m.window)
    window.push_back(json{{"cmd_pa", w.cmd_pa}, {"t_detected_s", vec_json<2>(w.t_detected_s)}, {"dt_s", w.dt_s},
                          {"oil_temp_c", w.oil_temp_c}});
  json active = json::array();
  for (int i = 0; i < kTheta0Size; ++i) active.push_back(m.active[i]);
  return json{{"calibration", vec_json<kTheta0Size>(m.calibration)},
              {"u", vec_json<kTheta0Size>(m.u)},
              {"u_prev", vec_json<kTheta0Size>(m.u_prev)},
              {"e_prev_s", vec_json<2>(m.e_prev)},
              {"has_prev", m.has_prev},
              {"jacobian_ready", m.jacobian_ready},
              {"jacobian_updates", m.jacobian_updates},
              {"f0_identified", m.f0_identified},
              {"f0_identified_u", m.f0_identified_u},
              {"updates", m.updates},
              {"stalled", m.stalled},
              {"resets", m.resets},
              {"gain_origin", m.gain_origin},
              {"best_error_s", m.best_error_s},
              {"pending_s", pending},
              {"active", active},
              {"window", window}};
}

AdapterMemory read_adapter(const json& j, int version) {
  if (!j.is_object()) throw std::invalid_argument("'adapter' must be an object");
  const Block b{j, "adapter"};
  AdapterMemory m;
  // Before version 3 the calibration's L2 is not known here: 0 (as it stays if such a state
  // is saved again), and u's is 1 (at it).
  m.calibration = theta0_of(b, "calibration", version, 0);
  if ((m.calibration.head<3>().array() <= 0).any() || m.calibration[3] < 0)
    throw std::invalid_argument("'adapter.calibration' must be positive (its L2 0 for not known)");
  m.u = theta0_of(b, "u", version, 1);
  m.u_prev = theta0_of(b, "u_prev", version, 1);
  if ((m.u.array() <= 0).any() || (m.u_prev.array() <= 0).any())
    throw std::invalid_argument("'adapter.u' and 'adapter.u_prev' must be positive");
  m.e_prev = b.vec<2>("e_prev_s");
  m.has_prev = b.flag("has_prev");
  m.jacobian_ready = b.flag("jacobian_ready");
  m.jacobian_updates = b.count("jacobian_updates");
  m.f0_identified = b.flag("f0_identified");
  m.f0_identified_u = b.finite("f0_identified_u");
  if (m.f0_identified_u <= 0) throw std::invalid_argument("'adapter.f0_identified_u' must be positive");
  m.updates = b.count("updates");
  m.stalled = b.count("stalled");
  m.resets = b.count("resets");
  m.gain_origin = b.count("gain_origin");
  if (m.gain_origin > m.updates) throw std::invalid_argument("'adapter.gain_origin' must not exceed 'adapter.updates'");
  m.best_error_s = b.finite("best_error_s");
  const json& pending = b.array("pending_s", kMaxPending);
  for (size_t k = 0; k < pending.size(); ++k) m.pending.push_back(vec_of<2>(pending[k], fmt::format("adapter.pending_s[{}]", k)));
  const json& act = b.at("active");
  const size_t n_active = version >= 3 ? kTheta0Size : 3;
  const std::string bad_active = fmt::format("'adapter.active' must hold {} of -1, 0, 1", n_active);
  if (!act.is_array() || act.size() != n_active) throw std::invalid_argument(bad_active);
  for (size_t i = 0; i < n_active; ++i) {
    const json& v = act[i];
    if (!v.is_number_integer() || v.get<int>() < -1 || v.get<int>() > 1) throw std::invalid_argument(bad_active);
    m.active[static_cast<Eigen::Index>(i)] = v.get<int>();
  }
  const json& window = b.array("window", kMaxWindow);
  for (size_t k = 0; k < window.size(); ++k) {
    const Block w{window[k], fmt::format("adapter.window[{}]", k)};
    if (!w.j.is_object()) throw std::invalid_argument(fmt::format("'{}' must be an object", w.where));
    WindowShift s;
    const json& cmd = w.array("cmd_pa", kMaxCommands);
    if (cmd.empty()) throw std::invalid_argument(fmt::format("'{}' must not be empty", w.name("cmd_pa")));
    s.cmd_pa.reserve(cmd.size());
    for (const json& v : cmd) {
      if (!v.is_number() || !(std::abs(v.get<double>()) <= kMaxCommandPa))
        throw std::invalid_argument(fmt::format("'{}' must hold pressures within +-{:g} Pa", w.name("cmd_pa"), kMaxCommandPa));
      s.cmd_pa.push_back(v.get<double>());
    }
    s.t_detected_s = w.vec<2>("t_detected_s");
    s.dt_s = w.finite("dt_s");
    if (!(s.dt_s > 0 && s.dt_s < 1)) throw std::invalid_argument(fmt::format("'{}' must be within (0, 1) s", w.name("dt_s")));
    s.oil_temp_c = w.finite("oil_temp_c");
    m.window.push_back(std::move(s));
  }
  return m;
}

json region3_drive_cells_json(const std::vector<Region3DriveCell>& cells) {
  json a = json::array();
  for (const Region3DriveCell& c : cells)
    a.push_back({{"oil_c", std::isfinite(c.oil_c) ? json(c.oil_c) : json(nullptr)},
                 {"trusted", c.trusted},
                 {"margin_pa", c.margin_pa},
                 {"early_misses", c.early_misses}});
  return a;
}

// One cell's values, from "region3_drive_cells" or (files written before session 15) the
// single cell's keys at the state's top level; `name(key)` names a key in messages.
template <class Name>
Region3DriveCell read_region3_drive_cell(const json& o, const char* trusted_key, const char* oil_key,
                                         const char* margin_key, const char* early_key, Name name) {
  Region3DriveCell c;
  if (o.contains(trusted_key)) {
    if (!o[trusted_key].is_boolean()) throw std::invalid_argument(fmt::format("'{}' must be true or false", name(trusted_key)));
    c.trusted = o[trusted_key].get<bool>();
  }
  // Absent or null: the cell answers for any oil (files from before the oil was kept).
  if (o.contains(oil_key) && !o[oil_key].is_null()) {
    const json& v = o[oil_key];
    c.oil_c = v.is_number() ? v.get<double>() : std::nan("");
    if (!(c.oil_c > -40 && c.oil_c < 160))
      throw std::invalid_argument(
          fmt::format("'{}' must be an oil temperature within (-40, 160) degC, or null", name(oil_key)));
  }
  if (o.contains(margin_key)) {
    const json& v = o[margin_key];
    c.margin_pa = v.is_number() ? v.get<double>() : std::nan("");
    if (!std::isfinite(c.margin_pa) || c.margin_pa > 10e6 || (c.margin_pa < 0 && c.margin_pa != -1))
      throw std::invalid_argument(
          fmt::format("'{}' must be a pressure within [0, 10 MPa], or -1 for none", name(margin_key)));
  }
  // Absent in files written before session 26: none counted.
  if (early_key && o.contains(early_key)) {
    const json& v = o[early_key];
    if (!v.is_number_integer() || v.get<int64_t>() < 0 || v.get<int64_t>() > 1000)
      throw std::invalid_argument(fmt::format("'{}' must be a whole number of shifts from 0 to 1000", name(early_key)));
    c.early_misses = static_cast<int>(v.get<int64_t>());
  }
  return c;
}

std::vector<Region3DriveCell> read_region3_drive_cells(const json& st) {
  const bool single = st.contains("region3_drive") || st.contains("region3_drive_oil_c") || st.contains("region3_drive_margin_pa");
  std::vector<Region3DriveCell> cells;
  if (!st.contains("region3_drive_cells")) {
    if (!single) return cells;
    const Region3DriveCell c = read_region3_drive_cell(st, "region3_drive", "region3_drive_oil_c", "region3_drive_margin_pa", nullptr,
                                                       [](const char* k) { return std::string(k); });
    if (c.trusted || c.margin_pa >= 0) cells.push_back(c);  // else nothing was learned in it
    return cells;
  }
  if (single)
    throw std::invalid_argument(
        "'region3_drive_cells' and the single cell's 'region3_drive' / 'region3_drive_oil_c' / "
        "'region3_drive_margin_pa' are both present: a file holds one or the other");
  const json& a = st["region3_drive_cells"];
  if (!a.is_array()) throw std::invalid_argument("'region3_drive_cells' must be an array");
  if (a.size() > kRegion3DriveCells)
    throw std::invalid_argument(fmt::format("'region3_drive_cells' holds {} cells, at most {}", a.size(), kRegion3DriveCells));
  for (size_t i = 0; i < a.size(); ++i) {
    if (!a[i].is_object()) throw std::invalid_argument(fmt::format("'region3_drive_cells[{}]' must be an object", i));
    cells.push_back(read_region3_drive_cell(a[i], "trusted", "oil_c", "margin_pa", "early_misses",
                                            [i](const char* k) { return fmt::format("region3_drive_cells[{}].{}", i, k); }));
  }
  return cells;
}

json state_json(const LearnedState& s) {
  json j{{"k1", s.k1},
              {"k2", s.k2},
              {"f0_n", s.f0_n},
              {"stroke_m", s.stroke_m},
              {"eps_s_pa", s.eps_s_pa},
              {"p_s_pa", s.p_s_pa},
              {"s2_paps", s.s2_paps},
              {"p_s_samples_pa", s.p_s_samples_pa},
              {"boost_cap_s", s.boost_cap_s},
              {"contact_samples_s", s.contact_samples_s},
              {"region3_drive_cells", region3_drive_cells_json(s.region3_drive_cells)},
              {"jacobian", matrix(s.jacobian)},
              {"covariance", json::array({matrix(s.covariance[0]), matrix(s.covariance[1])})},
              {"shifts", s.shifts},
              {"table_version", s.table_version}};
  if (s.adapter) j["adapter"] = adapter_json(*s.adapter);
  return j;
}

std::string crc_hex(const std::string& text) {
  const uLong c = crc32(crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(text.data()), static_cast<uInt>(text.size()));
  return fmt::format("{:08x}", static_cast<uint32_t>(c));
}

}  // namespace

bool AdapterMemory::operator==(const AdapterMemory& o) const {
  auto same_window = [](const std::vector<WindowShift>& a, const std::vector<WindowShift>& b) {
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i)
      if (a[i].cmd_pa != b[i].cmd_pa || a[i].t_detected_s != b[i].t_detected_s || a[i].dt_s != b[i].dt_s ||
          a[i].oil_temp_c != b[i].oil_temp_c)
        return false;
    return true;
  };
  return calibration == o.calibration && u == o.u && u_prev == o.u_prev && e_prev == o.e_prev && has_prev == o.has_prev &&
         jacobian_ready == o.jacobian_ready && f0_identified == o.f0_identified && f0_identified_u == o.f0_identified_u &&
         jacobian_updates == o.jacobian_updates && updates == o.updates && stalled == o.stalled && resets == o.resets &&
         gain_origin == o.gain_origin && best_error_s == o.best_error_s && pending == o.pending && active == o.active &&
         same_window(window, o.window);
}

bool LearnedState::operator==(const LearnedState& o) const {
  return adapter == o.adapter && k1 == o.k1 && k2 == o.k2 && f0_n == o.f0_n && stroke_m == o.stroke_m && eps_s_pa == o.eps_s_pa && p_s_pa == o.p_s_pa &&
         s2_paps == o.s2_paps && p_s_samples_pa == o.p_s_samples_pa && boost_cap_s == o.boost_cap_s &&
         contact_samples_s == o.contact_samples_s && region3_drive_cells == o.region3_drive_cells &&
         jacobian == o.jacobian &&
         covariance[0] == o.covariance[0] && covariance[1] == o.covariance[1] && shifts == o.shifts &&
         table_version == o.table_version;
}

const char* to_string(LoadStatus s) {
  switch (s) {
    case LoadStatus::kOk: return "ok";
    case LoadStatus::kMissing: return "missing";
    case LoadStatus::kUnreadable: return "unreadable";
    case LoadStatus::kNotJson: return "not JSON";
    case LoadStatus::kForeign: return "foreign";
    case LoadStatus::kWrongVersion: return "wrong version";
    case LoadStatus::kBadChecksum: return "bad checksum";
    case LoadStatus::kInvalid: return "invalid";
  }
  return "?";
}

std::string serialize_learned_state(const LearnedState& s) {
  const json st = state_json(s);
  const json doc{{"schema", kSchema}, {"version", kLearnedStateVersion}, {"crc32", crc_hex(st.dump())}, {"state", st}};
  return doc.dump(2) + "\n";
}

LoadResult parse_learned_state(const std::string& text, const std::string& source) {
  LoadResult r;
  json doc;
  try {
    doc = json::parse(text);
  } catch (const json::parse_error& e) {
    r.status = LoadStatus::kNotJson;
    r.message = fmt::format("learned state '{}' is not JSON (truncated or overwritten?): {}", source, e.what());
    return r;
  }
  if (!doc.is_object() || !doc.contains("schema") || doc["schema"] != kSchema) {
    r.status = LoadStatus::kForeign;
    r.message = fmt::format("'{}' is not a clutch-hil learned-state file (no schema \"{}\")", source, kSchema);
    return r;
  }
  if (!doc.contains("version") || !doc["version"].is_number_integer() || doc["version"].get<int>() < kOldestReadableVersion ||
      doc["version"].get<int>() > kLearnedStateVersion) {
    r.status = LoadStatus::kWrongVersion;
    r.message = fmt::format("learned state '{}' has version {}, this controller reads versions {} to {}", source,
                            doc.contains("version") ? doc["version"].dump() : "none", kOldestReadableVersion,
                            kLearnedStateVersion);
    return r;
  }
  const int version = doc["version"].get<int>();
  if (!doc.contains("state") || !doc.contains("crc32") || !doc["crc32"].is_string() ||
      doc["crc32"].get<std::string>() != crc_hex(doc["state"].dump())) {
    r.status = LoadStatus::kBadChecksum;
    r.message = fmt::format("learned state '{}' fails its CRC-32 check: the file is corrupt", source);
    return r;
  }
  try {
    const json& st = doc["state"];
    LearnedState s;
    s.k1 = positive(st, "k1");
    s.k2 = positive(st, "k2");
    s.f0_n = positive(st, "f0_n");
    if (version >= 3) {
      // 0: not known (a state read from an older file and saved again).
      s.stroke_m = st.at("stroke_m").get<double>();
      if (!(s.stroke_m >= 0 && s.stroke_m < 0.1))
        throw std::invalid_argument(fmt::format("'stroke_m' must be a length within [0, 0.1) m, 0 for not known (got {})", s.stroke_m));
    }
    s.eps_s_pa = positive(st, "eps_s_pa");
    s.p_s_pa = positive(st, "p_s_pa");
    s.s2_paps = st.at("s2_paps").get<double>();
    s.p_s_samples_pa = st.at("p_s_samples_pa").get<std::vector<double>>();
    // Added within version 2 (absent from its first files): no cap, no samples.
    if (st.contains("boost_cap_s")) {
      s.boost_cap_s = st["boost_cap_s"].get<double>();
      if (!std::isfinite(s.boost_cap_s) || s.boost_cap_s > 10) throw std::invalid_argument("'boost_cap_s' must be below 10 s");
    }
    s.region3_drive_cells = read_region3_drive_cells(st);
    if (st.contains("contact_samples_s")) {
      s.contact_samples_s = st["contact_samples_s"].get<std::vector<double>>();
      if (s.contact_samples_s.size() > 256) throw std::invalid_argument("'contact_samples_s' holds more than 256 entries");
      for (double v : s.contact_samples_s)
        if (!std::isfinite(v) || v <= 0 || v > 10) throw std::invalid_argument("'contact_samples_s' must hold times within (0, 10] s");
    }
    const json& cov = st.at("covariance");
    if (version >= 3) {
      read_matrix(st.at("jacobian"), s.jacobian, "jacobian");
      if (!cov.is_array() || cov.size() != 2) throw std::invalid_argument("'covariance' must hold two 4x4 matrices");
      read_matrix(cov[0], s.covariance[0], "covariance[0]");
      read_matrix(cov[1], s.covariance[1], "covariance[1]");
    } else {
      // K1, K2, F0's block; L2's column zero and its variance the default prior's (1).
      Eigen::Matrix<double, 2, 3> j3;
      Eigen::Matrix3d c3[2];
      read_matrix(st.at("jacobian"), j3, "jacobian");
      if (!cov.is_array() || cov.size() != 2) throw std::invalid_argument("'covariance' must hold two 3x3 matrices");
      read_matrix(cov[0], c3[0], "covariance[0]");
      read_matrix(cov[1], c3[1], "covariance[1]");
      s.jacobian.leftCols<3>() = j3;
      for (int r = 0; r < 2; ++r) s.covariance[r].topLeftCorner<3, 3>() = c3[r];
    }
    s.shifts = st.at("shifts").get<int64_t>();
    s.table_version = st.at("table_version").get<int64_t>();
    if (s.shifts < 0 || s.table_version < 0) throw std::invalid_argument("'shifts' and 'table_version' must be >= 0");
    if (version >= 2) {
      if (!st.contains("adapter"))
        throw std::invalid_argument(fmt::format("'adapter' is missing (a version-{} file has it)", version));
      s.adapter = read_adapter(st["adapter"], version);
    }
    r.status = LoadStatus::kOk;
    r.version = version;
    r.state = s;
  } catch (const std::exception& e) {
    r.status = LoadStatus::kInvalid;
    r.message = fmt::format("learned state '{}' has an invalid value: {}", source, e.what());
  }
  return r;
}

LoadResult load_learned_state(const std::string& path) {
  LoadResult r;
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    r.status = LoadStatus::kMissing;
    r.message = fmt::format("no learned state at '{}': starting from calibration", path);
    return r;
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    r.status = LoadStatus::kUnreadable;
    r.message = fmt::format("cannot read learned state '{}': {}", path, std::strerror(errno));
    return r;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_learned_state(ss.str(), path);
}

void save_learned_state(const std::string& path, const LearnedState& s) {
  namespace fs = std::filesystem;
  const std::string text = serialize_learned_state(s);
  const fs::path target(path);
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  const std::string tmp = (dir / ("." + target.filename().string() + ".tmp")).string();
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error(fmt::format("cannot write learned state '{}': {}", tmp, std::strerror(errno)));
  size_t off = 0;
  while (off < text.size()) {
    const ssize_t n = ::write(fd, text.data() + off, text.size() - off);
    if (n < 0) {
      const std::string why = std::strerror(errno);
      ::close(fd);
      ::unlink(tmp.c_str());
      throw std::runtime_error(fmt::format("cannot write learned state '{}': {}", tmp, why));
    }
    off += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    ::unlink(tmp.c_str());
    throw std::runtime_error(fmt::format("cannot flush learned state '{}': {}", tmp, std::strerror(errno)));
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    ::unlink(tmp.c_str());
    throw std::runtime_error(fmt::format("cannot replace learned state '{}': {}", path, why));
  }
  // The rename itself must reach the disk too.
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

LearnedStateWriter::LearnedStateWriter(std::string path) : path_(std::move(path)), thread_([this] { run(); }) {}

LearnedStateWriter::~LearnedStateWriter() {
  {
    std::lock_guard<std::mutex> lock(m_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

void LearnedStateWriter::submit(LearnedState s) {
  {
    std::lock_guard<std::mutex> lock(m_);
    pending_ = std::move(s);
  }
  cv_.notify_all();
}

void LearnedStateWriter::flush() {
  std::unique_lock<std::mutex> lock(m_);
  cv_.wait(lock, [this] { return !pending_ && !busy_; });
}

std::vector<std::string> LearnedStateWriter::errors() {
  if (!has_errors_.load(std::memory_order_acquire)) return {};
  std::lock_guard<std::mutex> lock(m_);
  has_errors_.store(false, std::memory_order_relaxed);
  return std::exchange(errors_, {});
}

int64_t LearnedStateWriter::written() const {
  std::lock_guard<std::mutex> lock(m_);
  return written_;
}

void LearnedStateWriter::run() {
  std::unique_lock<std::mutex> lock(m_);
  for (;;) {
    cv_.wait(lock, [this] { return pending_ || stop_; });
    if (!pending_) return;  // stopping with nothing left to write
    LearnedState s = std::move(*pending_);
    pending_.reset();
    busy_ = true;
    lock.unlock();
    std::string error;
    try {
      save_learned_state(path_, s);
    } catch (const std::exception& e) {
      error = e.what();
    }
    lock.lock();
    busy_ = false;
    if (error.empty()) ++written_;
    else {
      errors_.push_back(std::move(error));
      has_errors_.store(true, std::memory_order_release);
    }
    cv_.notify_all();
  }
}

std::string preserve_refused(const std::string& path) {
  for (int n = 1; n < 10000; ++n) {
    const std::string aside = fmt::format("{}.refused-{}", path, n);
    std::error_code ec;
    if (std::filesystem::exists(aside, ec)) continue;
    if (::rename(path.c_str(), aside.c_str()) != 0)
      throw std::runtime_error(fmt::format("cannot move refused learned state '{}' aside: {}", path, std::strerror(errno)));
    return aside;
  }
  throw std::runtime_error(fmt::format("too many refused learned-state files beside '{}'", path));
}

}  // namespace clutch_hil::controller
