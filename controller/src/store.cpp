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

json state_json(const LearnedState& s) {
  return json{{"k1", s.k1},
              {"k2", s.k2},
              {"f0_n", s.f0_n},
              {"eps_s_pa", s.eps_s_pa},
              {"p_s_pa", s.p_s_pa},
              {"s2_paps", s.s2_paps},
              {"p_s_samples_pa", s.p_s_samples_pa},
              {"jacobian", matrix(s.jacobian)},
              {"covariance", json::array({matrix(s.covariance[0]), matrix(s.covariance[1])})},
              {"shifts", s.shifts},
              {"table_version", s.table_version}};
}

std::string crc_hex(const std::string& text) {
  const uLong c = crc32(crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(text.data()), static_cast<uInt>(text.size()));
  return fmt::format("{:08x}", static_cast<uint32_t>(c));
}

}  // namespace

bool LearnedState::operator==(const LearnedState& o) const {
  return k1 == o.k1 && k2 == o.k2 && f0_n == o.f0_n && eps_s_pa == o.eps_s_pa && p_s_pa == o.p_s_pa &&
         s2_paps == o.s2_paps && p_s_samples_pa == o.p_s_samples_pa && jacobian == o.jacobian &&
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
  if (!doc.contains("version") || !doc["version"].is_number_integer() || doc["version"].get<int>() != kLearnedStateVersion) {
    r.status = LoadStatus::kWrongVersion;
    r.message = fmt::format("learned state '{}' has version {}, this controller reads version {}", source,
                            doc.contains("version") ? doc["version"].dump() : "none", kLearnedStateVersion);
    return r;
  }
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
    s.eps_s_pa = positive(st, "eps_s_pa");
    s.p_s_pa = positive(st, "p_s_pa");
    s.s2_paps = st.at("s2_paps").get<double>();
    s.p_s_samples_pa = st.at("p_s_samples_pa").get<std::vector<double>>();
    read_matrix(st.at("jacobian"), s.jacobian, "jacobian");
    const json& cov = st.at("covariance");
    if (!cov.is_array() || cov.size() != 2) throw std::invalid_argument("'covariance' must hold two 3x3 matrices");
    read_matrix(cov[0], s.covariance[0], "covariance[0]");
    read_matrix(cov[1], s.covariance[1], "covariance[1]");
    s.shifts = st.at("shifts").get<int64_t>();
    s.table_version = st.at("table_version").get<int64_t>();
    if (s.shifts < 0 || s.table_version < 0) throw std::invalid_argument("'shifts' and 'table_version' must be >= 0");
    r.status = LoadStatus::kOk;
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
