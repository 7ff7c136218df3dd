// simgen end to end: the command-line contract and its bad-input handling.

#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

namespace fs = std::filesystem;

struct Result {
  int code;
  std::string output;  // stdout and stderr
};

Result run(const std::string& args) {
  const std::string cmd = std::string(SIMGEN_BIN) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (p && fgets(buf.data(), buf.size(), p)) out += buf.data();
  const int status = p ? pclose(p) : -1;
  return {WEXITSTATUS(status), out};
}

class SimgenTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("robotd_simgen_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(SimgenTest, ListsTheScenarios) {
  const Result r = run("--list");
  EXPECT_EQ(r.code, 0);
  for (const char* name : {"in_ge_quad", "in_sp_slip", "od_3D", "dyn_car", "snow_road", "follow"}) {
    EXPECT_NE(r.output.find(name), std::string::npos) << name;
  }
}

TEST_F(SimgenTest, RecordsADatasetFolder) {
  const fs::path out = dir_ / "run";
  const Result r = run("--scenario dyn_person --seed 3 --no-images --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* f : {"calibration.json", "imu.txt", "wheels.txt", "groundtruth.txt", "groundtruth_body.txt"}) {
    EXPECT_TRUE(fs::exists(out / f)) << f;
  }
  EXPECT_FALSE(fs::exists(out.string() + ".incomplete"));
}

TEST_F(SimgenTest, SlipScenarioWritesItsSlipIntervals) {
  const fs::path out = dir_ / "slip";
  ASSERT_EQ(run("--scenario in_sp_slip --seed 1 --no-images --out " + out.string()).code, 0);
  std::ifstream in(out / "slip.txt");
  std::string line;
  int intervals = 0;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] != '#') ++intervals;
  }
  EXPECT_EQ(intervals, 6);
}

TEST_F(SimgenTest, RejectsAnUnknownScenario) {
  const Result r = run("--scenario in_ge_circle --seed 1 --out " + (dir_ / "x").string());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("unknown scenario 'in_ge_circle'"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "x"));
}

TEST_F(SimgenTest, RejectsABadSeed) {
  for (const char* seed : {"-1", "abc", "1.5", "99999999999999999999"}) {
    const Result r = run(std::string("--scenario in_ge_quad --seed ") + seed + " --out " + (dir_ / "x").string());
    EXPECT_EQ(r.code, 2) << seed;
    EXPECT_NE(r.output.find("--seed"), std::string::npos) << r.output;
  }
  EXPECT_EQ(run("--scenario in_ge_quad --out " + (dir_ / "x").string()).code, 2);  // no seed
}

TEST_F(SimgenTest, RefusesANonEmptyFolderUnlessForced) {
  const fs::path out = dir_ / "busy";
  fs::create_directories(out);
  std::ofstream(out / "keep.txt") << "mine";
  Result r = run("--scenario dyn_car --seed 1 --no-images --out " + out.string());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("not empty"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::exists(out / "keep.txt"));  // nothing lost
  r = run("--scenario dyn_car --seed 1 --no-images --force --out " + out.string());
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_FALSE(fs::exists(out / "keep.txt"));
  EXPECT_TRUE(fs::exists(out / "imu.txt"));
}

TEST_F(SimgenTest, AcceptsAnEmptyExistingFolder) {
  const fs::path out = dir_ / "empty";
  fs::create_directories(out);
  EXPECT_EQ(run("--scenario dyn_car --seed 1 --no-images --out " + out.string()).code, 0);
  EXPECT_TRUE(fs::exists(out / "imu.txt"));
}

TEST_F(SimgenTest, UnwritablePathIsAClearError) {
  // A regular file where a parent folder should be.
  std::ofstream(dir_ / "file") << "x";
  const Result r = run("--scenario dyn_car --seed 1 --no-images --out " + (dir_ / "file" / "run").string());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("simgen: "), std::string::npos);
  EXPECT_FALSE(fs::exists(dir_ / "file" / "run"));
}

TEST_F(SimgenTest, UsageErrors) {
  EXPECT_EQ(run("").code, 2);
  EXPECT_EQ(run("--scenario in_ge_quad --seed 1").code, 2);  // no --out
  EXPECT_EQ(run("--bogus").code, 2);
  EXPECT_EQ(run("--scenario in_ge_quad --seed 1 --style sparse --out x").code, 2);  // style is for follow
}

TEST_F(SimgenTest, FollowNeedsATrajectoryAndDrivesARealOne) {
  EXPECT_EQ(run("--scenario follow --seed 1 --out " + (dir_ / "f").string()).code, 1);
  const fs::path file = fs::path(ROBOT_SHARED_DATA_DIR) / "trajectories/openloris_cafe1-1.txt";
  if (!fs::exists(file)) GTEST_SKIP() << "shared data not found at " << file;
  const Result r = run("--scenario follow --seed 1 --no-images --style sparse --trajectory " + file.string() +
                       " --out " + (dir_ / "f").string());
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(fs::exists(dir_ / "f" / "groundtruth_body.txt"));
  const fs::path fast = fs::path(ROBOT_SHARED_DATA_DIR) / "trajectories/openloris_corridor1-2.txt";
  const Result bad = run("--scenario follow --seed 1 --no-images --trajectory " + fast.string() +
                         " --out " + (dir_ / "g").string());
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.output.find("exceeds the robot's limits"), std::string::npos) << bad.output;
}

}  // namespace
