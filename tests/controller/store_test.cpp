// The learned-state store on a real file system: round trip, atomic replacement, and every
// kind of bad file refused with a message naming it, the file left untouched.
#include "clutch_hil/controller/store.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

using namespace clutch_hil::controller;
namespace fs = std::filesystem;

namespace {
LearnedState sample() {
  LearnedState s;
  s.k1 = 1.2e-10;
  s.k2 = 1.15e-7;
  s.f0_n = 931.5;
  s.eps_s_pa = 8e3;
  s.p_s_pa = 1.23e5;
  s.s2_paps = 1e5;
  s.p_s_samples_pa = {1.21e5, 1.24e5, 1.235e5};
  s.jacobian << -1e9, -2e6, 3e-4, -4e9, -5e6, 6e-4;
  s.covariance[0] = Eigen::Matrix3d::Identity() * 0.5;
  s.covariance[1](0, 1) = s.covariance[1](1, 0) = 0.1;
  s.shifts = 42;
  s.table_version = 7;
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
  EXPECT_TRUE(*r.state == sample());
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
  future.replace(future.find("\"version\": 1"), 12, "\"version\": 2");
  write(future);
  const LoadResult r = load_learned_state(path_);
  EXPECT_EQ(r.status, LoadStatus::kWrongVersion);
  EXPECT_NE(r.message.find("version 2"), std::string::npos);
}

TEST_F(StoreTest, OutOfRangeValuesWithAValidChecksumAreInvalid) {
  LearnedState s = sample();
  s.k1 = -1.0;  // a writer bug, checksummed faithfully
  write(serialize_learned_state(s));
  const LoadResult r = load_learned_state(path_);
  EXPECT_EQ(r.status, LoadStatus::kInvalid);
  EXPECT_NE(r.message.find("'k1' must be positive"), std::string::npos);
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
