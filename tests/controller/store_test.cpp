// The learned-state store on a real file system: round trip, atomic replacement, and every
// kind of bad file refused with a message naming it, the file left untouched.
#include "clutch_hil/controller/store.hpp"

#include <gtest/gtest.h>
#include <zlib.h>

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <functional>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

using namespace clutch_hil::controller;
namespace fs = std::filesystem;

namespace {
LearnedState sample() {
  LearnedState s;
  s.k1 = 1.2e-10;
  s.k2 = 1.15e-7;
  s.f0_n = 931.5;
  s.stroke_m = 1.55e-3;
  s.eps_s_pa = 8e3;
  s.p_s_pa = 1.23e5;
  s.s2_paps = 1e5;
  s.p_s_samples_pa = {1.21e5, 1.24e5, 1.235e5};
  s.boost_cap_s = 0.1234;
  s.contact_samples_s = {0.121, 0.1274, 0.125};
  s.region3_drive_cells = {{80.0, false, -1}, {95.0, true, 85e3, 1}};
  s.jacobian << -1e9, -2e6, 3e-4, 0.11, -4e9, -5e6, 6e-4, 0.13;
  s.covariance[0] = Theta0Covariance::Identity() * 0.5;
  s.covariance[1](0, 1) = s.covariance[1](1, 0) = 0.1;
  s.shifts = 42;
  s.table_version = 7;
  AdapterMemory& m = s.adapter.emplace();
  m.calibration = Theta0(1.76e-10, 1.01e-7, 920.0, 1.4e-3);
  m.u = Theta0(0.6818181818181818, 1.1386138613861385, 1.0125, 1.1071428571428572);
  m.u_prev = Theta0(0.7, 1.1, 1.0125, 1.1);
  m.e_prev = Eigen::Vector2d(-0.0031, 0.0012);
  m.has_prev = m.jacobian_ready = m.f0_identified = true;
  m.f0_identified_u = 1.0125;
  m.jacobian_updates = 5;
  m.updates = 6;
  m.stalled = 1;
  m.resets = 0;
  m.gain_origin = 2;
  m.best_error_s = 0.0021;
  m.pending = {Eigen::Vector2d(0.001, -0.002)};
  m.active << 0, -1, 1, 0;
  m.window = {{{600e3, 600e3, 1.1e5, 1.0 / 3.0}, Eigen::Vector2d(0.121, 0.236), 0.002, 80},
              {{600e3, 1.2e5}, Eigen::Vector2d(0.125, 0.24), 0.002, 79.5}};
  return s;
}

// A store document checksummed as the store does it (CRC-32 of the state's canonical
// dump): a writer that put something else there, faithfully.
std::string checksummed(nlohmann::json doc) {
  const std::string st = doc["state"].dump();
  const uLong c = crc32(crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(st.data()), static_cast<uInt>(st.size()));
  char hex[9];
  std::snprintf(hex, sizeof hex, "%08lx", static_cast<unsigned long>(c));
  doc["crc32"] = hex;
  return doc.dump(2) + "\n";
}

// The text of `s` as a controller of an older version wrote it: before version 3, theta0
// of three (no "stroke_m", the Jacobian 2 x 3, the covariances and the adapter's vectors
// of three); before version 2, no adapter memory.
std::string old_version_text(const LearnedState& s, int version) {
  nlohmann::json doc = nlohmann::json::parse(serialize_learned_state(s));
  nlohmann::json& st = doc["state"];
  doc["version"] = version;
  st.erase("stroke_m");
  for (auto& row : st["jacobian"]) row.erase(3);
  for (auto& cov : st["covariance"]) {
    cov.erase(3);
    for (auto& row : cov) row.erase(3);
  }
  if (version < 2) {
    st.erase("adapter");
  } else if (st.contains("adapter")) {
    for (const char* key : {"calibration", "u", "u_prev", "active"}) st["adapter"][key].erase(3);
  }
  return checksummed(doc);
}

// What an older file holds of `s`: L2 (and its calibration) unknown, its Jacobian column
// zero, its covariance the default's.
LearnedState as_read_from_version(LearnedState s, int version) {
  s.stroke_m = 0;
  s.jacobian.col(3).setZero();
  for (auto& c : s.covariance) {
    c.row(3).setZero();
    c.col(3).setZero();
    c(3, 3) = 1;
  }
  if (version < 2) {
    s.adapter.reset();
  } else {
    s.adapter->calibration[3] = 0;
    s.adapter->u[3] = s.adapter->u_prev[3] = 1;
    s.adapter->active[3] = 0;
  }
  return s;
}

class StoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / fs::path("clutch-store-" + std::to_string(::getpid()) + "-" +
                                                ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    path_ = (dir_ / "learned.json").string();
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string read() {
    std::ifstream in(path_, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  void write(const std::string& text) { std::ofstream(path_, std::ios::binary) << text; }
  fs::path dir_;
  std::string path_;
};
}  // namespace

TEST_F(StoreTest, RoundTripsExactly) {
  save_learned_state(path_, sample());
  const LoadResult r = load_learned_state(path_);
  ASSERT_EQ(r.status, LoadStatus::kOk) << r.message;
  EXPECT_EQ(r.version, kLearnedStateVersion);
  ASSERT_TRUE(r.state->adapter.has_value());
  EXPECT_TRUE(*r.state == sample());  // the adapter's memory too, to the last bit
  // Nothing but the file itself is left in the folder (no temporary).
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 1);
}

TEST_F(StoreTest, MissingFileMeansCalibration) {
  const LoadResult r = load_learned_state(path_);
  EXPECT_EQ(r.status, LoadStatus::kMissing);
  EXPECT_NE(r.message.find("starting from calibration"), std::string::npos);
}

TEST_F(StoreTest, ACorruptFileIsRefusedAndLeftAlone) {
  save_learned_state(path_, sample());
  std::string text = read();
  text[text.find("931.5") + 1] = '4';  // one flipped digit
  write(text);
  const LoadResult r = load_learned_state(path_);
  EXPECT_EQ(r.status, LoadStatus::kBadChecksum);
  EXPECT_NE(r.message.find("CRC-32"), std::string::npos);
  EXPECT_NE(r.message.find(path_), std::string::npos);
  EXPECT_EQ(read(), text);  // untouched
}

TEST_F(StoreTest, TruncatedForeignAndFutureFilesAreRefusedByKind) {
  save_learned_state(path_, sample());
  const std::string good = read();
  write(good.substr(0, good.size() / 2));
  EXPECT_EQ(load_learned_state(path_).status, LoadStatus::kNotJson);
  write("{\"name\": \"somebody else's file\"}");
  EXPECT_EQ(load_learned_state(path_).status, LoadStatus::kForeign);
  std::string future = good;
  future.replace(future.find("\"version\": 3"), 12, "\"version\": 4");
  write(future);
  const LoadResult r = load_learned_state(path_);
  EXPECT_EQ(r.status, LoadStatus::kWrongVersion);
  EXPECT_NE(r.message.find("version 4"), std::string::npos);
  EXPECT_NE(r.message.find("reads versions 1 to 3"), std::string::npos);
}

TEST_F(StoreTest, AVersionOneFileIsReadWithoutTheAdapterMemory) {
  write(old_version_text(sample(), 1));
  const LoadResult r = load_learned_state(path_);
  ASSERT_EQ(r.status, LoadStatus::kOk) << r.message;
  EXPECT_EQ(r.version, 1);
  EXPECT_FALSE(r.state->adapter.has_value());
  EXPECT_TRUE(*r.state == as_read_from_version(sample(), 1));
  // A version-2 file must carry the memory.
  nlohmann::json v2 = nlohmann::json::parse(old_version_text(sample(), 1));
  v2["version"] = 2;
  write(checksummed(v2));
  const LoadResult bad = load_learned_state(path_);
  EXPECT_EQ(bad.status, LoadStatus::kInvalid);
  EXPECT_NE(bad.message.find("'adapter' is missing"), std::string::npos) << bad.message;
}

TEST_F(StoreTest, AVersionTwoFileIsReadWithTheStrokeAtItsCalibration) {
  write(old_version_text(sample(), 2));
  const LoadResult r = load_learned_state(path_);
  ASSERT_EQ(r.status, LoadStatus::kOk) << r.message;
  EXPECT_EQ(r.version, 2);
  ASSERT_TRUE(r.state->adapter.has_value());
  EXPECT_TRUE(*r.state == as_read_from_version(sample(), 2));
  // Saved again, it is a version-3 file that reads back as it was.
  save_learned_state(path_, *r.state);
  const LoadResult again = load_learned_state(path_);
  ASSERT_EQ(again.status, LoadStatus::kOk) << again.message;
  EXPECT_EQ(again.version, 3);
  EXPECT_TRUE(*again.state == *r.state);
  // A version-3 file must hold theta0 of four, and a version-2 one of three.
  nlohmann::json doc = nlohmann::json::parse(old_version_text(sample(), 2));
  doc["version"] = 3;
  write(checksummed(doc));
  const LoadResult short3 = load_learned_state(path_);
  EXPECT_EQ(short3.status, LoadStatus::kInvalid);
  EXPECT_NE(short3.message.find("'stroke_m'"), std::string::npos) << short3.message;
  doc = nlohmann::json::parse(serialize_learned_state(sample()));
  doc["version"] = 2;
  write(checksummed(doc));
  const LoadResult long2 = load_learned_state(path_);
  EXPECT_EQ(long2.status, LoadStatus::kInvalid);
  EXPECT_NE(long2.message.find("'jacobian' must be a 2x3 matrix"), std::string::npos) << long2.message;
}

TEST_F(StoreTest, BadAdapterMemoryIsRefusedNamingTheEntry) {
  struct Case {
    const char* what;
    std::function<void(AdapterMemory&)> spoil;
    const char* message;
  };
  const Case cases[] = {
      {"a command", [](AdapterMemory& m) { m.window[1].cmd_pa[0] = 1e12; }, "'adapter.window[1].cmd_pa' must hold pressures"},
      {"no commands", [](AdapterMemory& m) { m.window[0].cmd_pa.clear(); }, "'adapter.window[0].cmd_pa' must not be empty"},
      {"a step", [](AdapterMemory& m) { m.window[0].dt_s = 0; }, "'adapter.window[0].dt_s' must be within (0, 1) s"},
      {"the calibration", [](AdapterMemory& m) { m.calibration[1] = -1; }, "'adapter.calibration' must be positive"},
      {"theta0", [](AdapterMemory& m) { m.u[0] = 0; }, "'adapter.u' and 'adapter.u_prev' must be positive"},
      {"a bound", [](AdapterMemory& m) { m.active[2] = 2; }, "'adapter.active' must hold 4 of -1, 0, 1"},
      {"the stroke's calibration", [](AdapterMemory& m) { m.calibration[3] = -1e-3; }, "'adapter.calibration' must be positive"},
      {"the schedule", [](AdapterMemory& m) { m.gain_origin = m.updates + 1; }, "'adapter.gain_origin' must not exceed"},
      {"a count", [](AdapterMemory& m) { m.stalled = -1; }, "'adapter.stalled' must be a count"},
  };
  for (const Case& c : cases) {
    LearnedState s = sample();
    c.spoil(*s.adapter);
    write(serialize_learned_state(s));  // checksummed faithfully: only the values are wrong
    const LoadResult r = load_learned_state(path_);
    EXPECT_EQ(r.status, LoadStatus::kInvalid) << c.what;
    EXPECT_NE(r.message.find(c.message), std::string::npos) << c.what << ": " << r.message;
    EXPECT_NE(r.message.find(path_), std::string::npos) << c.what;
  }
  // A window longer than any writer keeps is refused before it is re-run.
  LearnedState s = sample();
  s.adapter->window.assign(300, s.adapter->window[0]);
  write(serialize_learned_state(s));
  const LoadResult r = load_learned_state(path_);
  EXPECT_EQ(r.status, LoadStatus::kInvalid);
  EXPECT_NE(r.message.find("'adapter.window' must be a list of at most 256"), std::string::npos) << r.message;
}

TEST_F(StoreTest, OutOfRangeValuesWithAValidChecksumAreInvalid) {
  LearnedState s = sample();
  s.k1 = -1.0;  // a writer bug, checksummed faithfully
  write(serialize_learned_state(s));
  const LoadResult r = load_learned_state(path_);
  EXPECT_EQ(r.status, LoadStatus::kInvalid);
  EXPECT_NE(r.message.find("'k1' must be positive"), std::string::npos);
  s = sample();
  s.stroke_m = -1e-3;
  write(serialize_learned_state(s));
  EXPECT_NE(load_learned_state(path_).message.find("'stroke_m' must be a length within [0, 0.1) m"), std::string::npos);
  s = sample();
  s.contact_samples_s[1] = -0.1;
  write(serialize_learned_state(s));
  EXPECT_NE(load_learned_state(path_).message.find("'contact_samples_s' must hold times within (0, 10] s"), std::string::npos);
}


TEST_F(StoreTest, TheRegion3DriveCellsAreKeptAndABadCellIsRefusedByName) {
  const LearnedState s = sample();
  save_learned_state(path_, s);
  const LoadResult r = load_learned_state(path_);
  ASSERT_EQ(r.status, LoadStatus::kOk) << r.message;
  ASSERT_EQ(r.state->region3_drive_cells.size(), 2u);
  EXPECT_EQ(r.state->region3_drive_cells[1].oil_c, 95);
  EXPECT_TRUE(r.state->region3_drive_cells[1].trusted);
  EXPECT_EQ(r.state->region3_drive_cells[1].margin_pa, 85e3);
  EXPECT_EQ(r.state->region3_drive_cells[1].early_misses, 1);
  const nlohmann::json good = nlohmann::json::parse(serialize_learned_state(s));
  write(checksummed(good));  // the forging itself is sound
  ASSERT_EQ(load_learned_state(path_).status, LoadStatus::kOk) << load_learned_state(path_).message;
  // A null oil is a cell for any oil, and round-trips as such.
  nlohmann::json doc = good;
  doc["state"]["region3_drive_cells"][0]["oil_c"] = nullptr;
  write(checksummed(doc));
  const LoadResult any = load_learned_state(path_);
  ASSERT_EQ(any.status, LoadStatus::kOk) << any.message;
  EXPECT_TRUE(std::isnan(any.state->region3_drive_cells[0].oil_c));
  save_learned_state(path_, *any.state);
  EXPECT_TRUE(load_learned_state(path_).state == *any.state);
  // A file from before session 26 has no early misses counted: none.
  doc = good;
  doc["state"]["region3_drive_cells"][1].erase("early_misses");
  write(checksummed(doc));
  const LoadResult older = load_learned_state(path_);
  ASSERT_EQ(older.status, LoadStatus::kOk) << older.message;
  EXPECT_EQ(older.state->region3_drive_cells[1].early_misses, 0);
  const std::vector<std::pair<std::function<void(nlohmann::json&)>, std::string>> bad = {
      {[](nlohmann::json& c) { c[1]["trusted"] = "yes"; }, "'region3_drive_cells[1].trusted' must be true or false"},
      {[](nlohmann::json& c) { c[1]["oil_c"] = 200.0; }, "'region3_drive_cells[1].oil_c' must be an oil temperature"},
      {[](nlohmann::json& c) { c[1]["oil_c"] = "95 degC"; }, "'region3_drive_cells[1].oil_c' must be an oil temperature"},
      {[](nlohmann::json& c) { c[1]["margin_pa"] = -5e3; }, "'region3_drive_cells[1].margin_pa' must be a pressure"},
      {[](nlohmann::json& c) { c[1]["margin_pa"] = 1e9; }, "'region3_drive_cells[1].margin_pa' must be a pressure"},
      {[](nlohmann::json& c) { c[1]["early_misses"] = -1; }, "'region3_drive_cells[1].early_misses' must be a whole number"},
      {[](nlohmann::json& c) { c[1]["early_misses"] = 1.5; }, "'region3_drive_cells[1].early_misses' must be a whole number"},
      {[](nlohmann::json& c) { c[0] = 80.0; }, "'region3_drive_cells[0]' must be an object"},
      {[](nlohmann::json& c) { c = "none"; }, "'region3_drive_cells' must be an array"},
      {[](nlohmann::json& c) {
         for (int i = 0; i < 40; ++i) c.push_back(c[0]);
       },
       "'region3_drive_cells' holds 42 cells, at most 32"},
  };
  for (const auto& [forge, message] : bad) {
    doc = good;
    forge(doc["state"]["region3_drive_cells"]);
    write(checksummed(doc));
    const std::string before = read();
    const LoadResult refused = load_learned_state(path_);
    EXPECT_EQ(refused.status, LoadStatus::kInvalid) << message;
    EXPECT_NE(refused.message.find(message), std::string::npos) << refused.message;
    EXPECT_EQ(read(), before);  // left as it was
  }
}

// Files written in sessions 10-14 held one cell as keys of the state: "region3_drive" (its
// trust), "region3_drive_oil_c" (its oil; absent or null: any oil) and
// "region3_drive_margin_pa" (-1 or absent: none learned).
TEST_F(StoreTest, AFileWithTheSingleCellsKeysReadsAsOneCell) {
  nlohmann::json doc = nlohmann::json::parse(serialize_learned_state(sample()));
  nlohmann::json& st = doc["state"];
  st.erase("region3_drive_cells");
  st["region3_drive"] = true;
  st["region3_drive_oil_c"] = 95.0;
  st["region3_drive_margin_pa"] = 85e3;
  auto load = [&] {
    write(checksummed(doc));
    return load_learned_state(path_);
  };
  LoadResult r = load();
  ASSERT_EQ(r.status, LoadStatus::kOk) << r.message;
  ASSERT_EQ(r.state->region3_drive_cells.size(), 1u);
  EXPECT_TRUE((r.state->region3_drive_cells[0] == Region3DriveCell{95.0, true, 85e3}));
  // Saved again, it is a table of one cell.
  save_learned_state(path_, *r.state);
  EXPECT_TRUE(load_learned_state(path_).state == *r.state);
  for (bool erase : {true, false}) {
    if (erase) st.erase("region3_drive_oil_c");
    else st["region3_drive_oil_c"] = nullptr;
    r = load();
    ASSERT_EQ(r.status, LoadStatus::kOk) << r.message;
    ASSERT_EQ(r.state->region3_drive_cells.size(), 1u);
    EXPECT_TRUE(std::isnan(r.state->region3_drive_cells[0].oil_c));  // a trust for any oil, as it was
  }
  st.erase("region3_drive_margin_pa");
  r = load();
  ASSERT_EQ(r.status, LoadStatus::kOk) << r.message;
  EXPECT_EQ(r.state->region3_drive_cells.at(0).margin_pa, -1);
  st["region3_drive"] = false;  // nothing learned in the cell: none
  r = load();
  ASSERT_EQ(r.status, LoadStatus::kOk) << r.message;
  EXPECT_TRUE(r.state->region3_drive_cells.empty());
  st.erase("region3_drive");  // files from before the drive: none
  r = load();
  ASSERT_EQ(r.status, LoadStatus::kOk) << r.message;
  EXPECT_TRUE(r.state->region3_drive_cells.empty());
  const std::vector<std::pair<std::function<void(nlohmann::json&)>, std::string>> bad = {
      {[](nlohmann::json& s) { s["region3_drive"] = "yes"; }, "'region3_drive' must be true or false"},
      {[](nlohmann::json& s) { s["region3_drive_oil_c"] = -60.0; }, "'region3_drive_oil_c' must be an oil temperature"},
      {[](nlohmann::json& s) { s["region3_drive_margin_pa"] = "85 kPa"; }, "'region3_drive_margin_pa' must be a pressure"},
      {[](nlohmann::json& s) { s["region3_drive_cells"] = nlohmann::json::array(); s["region3_drive"] = true; },
       "'region3_drive_cells' and the single cell's"},
  };
  const nlohmann::json base = st;
  for (const auto& [forge, message] : bad) {
    st = base;
    forge(st);
    r = load();
    EXPECT_EQ(r.status, LoadStatus::kInvalid) << message;
    EXPECT_NE(r.message.find(message), std::string::npos) << r.message;
  }
}

TEST_F(StoreTest, RefusedFileIsPreservedAsideBeforeAFreshSave) {
  write("garbage");
  const std::string aside = preserve_refused(path_);
  EXPECT_EQ(aside, path_ + ".refused-1");
  save_learned_state(path_, sample());
  std::ifstream in(aside);
  std::string kept((std::istreambuf_iterator<char>(in)), {});
  EXPECT_EQ(kept, "garbage");
  EXPECT_EQ(load_learned_state(path_).status, LoadStatus::kOk);
  write("more garbage");
  EXPECT_EQ(preserve_refused(path_), path_ + ".refused-2");
}

TEST_F(StoreTest, AFailedSaveKeepsTheOldFile) {
  save_learned_state(path_, sample());
  const std::string before = read();
  EXPECT_THROW(save_learned_state((dir_ / "no-such-dir" / "learned.json").string(), sample()), std::runtime_error);
  // Replace the target with a directory: rename onto it fails, the temporary is cleaned up.
  const std::string blocked = (dir_ / "blocked").string();
  fs::create_directories(fs::path(blocked) / "inner");
  EXPECT_THROW(save_learned_state(blocked, sample()), std::runtime_error);
  EXPECT_FALSE(fs::exists(dir_ / ".blocked.tmp"));
  EXPECT_EQ(read(), before);
}

TEST_F(StoreTest, TheWriterSavesTheLatestStateOffTheCallersThread) {
  std::vector<std::string> errors;
  {
    LearnedStateWriter w(path_);
    for (int i = 1; i <= 50; ++i) {
      LearnedState s = sample();
      s.shifts = i;
      w.submit(std::move(s));  // a burst: states superseded before their turn are skipped
    }
    w.flush();
    const LoadResult r = load_learned_state(path_);
    ASSERT_EQ(r.status, LoadStatus::kOk) << r.message;
    EXPECT_EQ(r.state->shifts, 50);  // the latest, whole
    EXPECT_GE(w.written(), 1);
    EXPECT_LE(w.written(), 50);
    LearnedState last = sample();
    last.shifts = 51;
    w.submit(last);  // left pending: the destructor writes it
    errors = w.errors();
  }
  EXPECT_TRUE(errors.empty());
  EXPECT_EQ(load_learned_state(path_).state->shifts, 51);
}

TEST_F(StoreTest, TheWritersFailuresAreReportedAndTheNextStateIsTriedAgain) {
  const std::string dir = (dir_ / "later").string();
  LearnedStateWriter w(dir + "/learned.json");
  w.submit(sample());
  w.flush();
  const std::vector<std::string> errors = w.errors();
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_NE(errors[0].find("cannot write learned state"), std::string::npos) << errors[0];
  EXPECT_NE(errors[0].find(dir), std::string::npos) << errors[0];
  EXPECT_TRUE(w.errors().empty());  // each failure reported once
  EXPECT_EQ(w.written(), 0);
  fs::create_directories(dir);  // the file system comes back
  w.submit(sample());
  w.flush();
  EXPECT_TRUE(w.errors().empty());
  EXPECT_EQ(w.written(), 1);
  EXPECT_EQ(load_learned_state(dir + "/learned.json").status, LoadStatus::kOk);
}
