// End-to-end tests of the slam_eval binary: output, exit codes, plot file.

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <numbers>
#include <regex>
#include <sstream>

#include "eval_test_util.hpp"
#include "slam/io/trajectory.hpp"

namespace slam::eval {
namespace {

using testing::moved;
using testing::pose_at;
using testing::read_text;
using testing::some_rigid_transform;
using testing::TempDir;
using testing::write_precise_tum;
using testing::xml_problem;

const std::string kFixtures = ROBOT_FIXTURES_DIR "/eval";
const char* const kFr1Xyz = ROBOT_SHARED_DATA_DIR "/trajectories/rgbd_dataset_freiburg1_xyz.txt";

struct CliRun {
  int exit_code = -1;
  std::string out;
  std::string err;
};

std::string quoted(const std::string& s) {
  std::string q = "'";
  for (const char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

CliRun slam_eval(const TempDir& dir, const std::vector<std::string>& args) {
  std::string cmd = quoted(SLAM_EVAL_BIN);
  for (const auto& a : args) cmd += " " + quoted(a);
  const auto out = dir / "stdout.txt";
  const auto err = dir / "stderr.txt";
  cmd += " >" + quoted(out.string()) + " 2>" + quoted(err.string());
  const int status = std::system(cmd.c_str());
  CliRun r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = read_text(out);
  r.err = read_text(err);
  return r;
}

/// The number after "ATE rmse " in the human summary.
double summary_ate_rmse(const std::string& out) {
  std::smatch m;
  const std::regex re("ATE rmse ([-+0-9.eE]+) m");
  if (!std::regex_search(out, m, re)) return NAN;
  return std::stod(m[1].str());
}

TEST(SlamEvalCliTest, JsonHasTheContractKeysAndTheHandComputedAte) {
  TempDir dir;
  const CliRun r = slam_eval(
      dir, {kFixtures + "/square_groundtruth.txt", kFixtures + "/square_estimate.txt", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);  // exactly one JSON object on stdout
  // See the fixture's comment and AteTest.HandComputedSquare: rmse sqrt(0.1), mean 0.2 sqrt2.
  EXPECT_NEAR(j["ate"]["rmse"].get<double>(), std::sqrt(0.1), 1e-9);
  EXPECT_NEAR(j["ate"]["mean"].get<double>(), 0.2 * std::numbers::sqrt2, 1e-9);
  EXPECT_NEAR(j["ate"]["median"].get<double>(), 0.2 * std::numbers::sqrt2, 1e-9);
  EXPECT_NEAR(j["ate"]["std"].get<double>(), 0.1 * std::numbers::sqrt2, 1e-9);
  EXPECT_NEAR(j["ate"]["min"].get<double>(), 0.1 * std::numbers::sqrt2, 1e-9);
  EXPECT_NEAR(j["ate"]["max"].get<double>(), 0.3 * std::numbers::sqrt2, 1e-9);
  EXPECT_EQ(j["pairs"], 4);
  EXPECT_EQ(j["gt_poses"], 4);
  EXPECT_EQ(j["est_poses"], 4);
  ASSERT_TRUE(j["rpe"].is_object());
  EXPECT_TRUE(j["rpe"].contains("trans_rmse"));
  EXPECT_TRUE(j["rpe"].contains("rot_rmse_deg"));
  EXPECT_EQ(j["rpe"]["pairs"], 2);  // (0,1), (1,2); j = 3 is the last pose, dropped
  EXPECT_EQ(j["alignment"]["kind"], "se3");
  EXPECT_EQ(j["alignment"]["scale"], 1.0);
}

TEST(SlamEvalCliTest, RigidlyMovedRealTrajectoryPrintsZeroAte) {
  if (!std::filesystem::exists(kFr1Xyz)) GTEST_SKIP() << "shared data absent: " << kFr1Xyz;
  TempDir dir;
  const auto gt = io::read_tum_trajectory(kFr1Xyz);
  write_precise_tum(dir / "moved.txt", moved(gt, some_rigid_transform()));
  const CliRun human = slam_eval(dir, {kFr1Xyz, (dir / "moved.txt").string()});
  ASSERT_EQ(human.exit_code, 0) << human.err;
  EXPECT_LT(summary_ate_rmse(human.out), 1e-9) << human.out;
  EXPECT_NE(human.out.find("pairs " + std::to_string(gt.size()) + " (of "), std::string::npos);
  const CliRun json = slam_eval(dir, {kFr1Xyz, (dir / "moved.txt").string(), "--json"});
  ASSERT_EQ(json.exit_code, 0) << json.err;
  const auto j = nlohmann::json::parse(json.out);
  EXPECT_LT(j["ate"]["rmse"].get<double>(), 1e-9);
  EXPECT_LT(j["ate"]["max"].get<double>(), 1e-9);
  EXPECT_LT(j["rpe"]["trans_rmse"].get<double>(), 1e-9);
  EXPECT_LT(j["rpe"]["rot_rmse_deg"].get<double>(), 1e-6);
}

TEST(SlamEvalCliTest, KnownAddedNoisePrintsTheKnownRmse) {
  // Alternating +-d along a fixed direction on a full circle of an even number of poses: the
  // alignment cannot absorb it (see AteTest.AlternatingNoiseOnAFullCircleGivesItsExactRmse), so
  // the RMSE is d.
  TempDir dir;
  const double d = 0.0125;
  const Eigen::Vector3d u = Eigen::Vector3d(1.0, 2.0, -0.5).normalized();
  std::vector<api::StampedPose> gt;
  std::vector<api::StampedPose> est;
  for (int i = 0; i < 300; ++i) {
    const double a = 2.0 * std::numbers::pi * i / 300;
    const Eigen::Vector3d p(2.5 * std::cos(a), 2.5 * std::sin(a), 0.3);
    gt.push_back(pose_at(1000.0 + 0.04 * i, p));
    est.push_back(pose_at(1000.0 + 0.04 * i + 0.003, p + (i % 2 ? -d : d) * u));
  }
  write_precise_tum(dir / "gt.txt", gt);
  write_precise_tum(dir / "est.txt", moved(est, some_rigid_transform()));
  const CliRun r =
      slam_eval(dir, {(dir / "gt.txt").string(), (dir / "est.txt").string(), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_NEAR(j["ate"]["rmse"].get<double>(), d, 1e-9);
  EXPECT_EQ(j["pairs"], 300);
  const CliRun human = slam_eval(dir, {(dir / "gt.txt").string(), (dir / "est.txt").string()});
  EXPECT_NE(human.out.find("ATE rmse 0.012500 m"), std::string::npos) << human.out;
}

TEST(SlamEvalCliTest, OptionsReachTheEvaluation) {
  TempDir dir;
  std::vector<api::StampedPose> gt;
  std::vector<api::StampedPose> est;
  for (int i = 0; i < 200; ++i) {
    const double t = 0.05 * i;
    const Eigen::Vector3d p(std::cos(t), std::sin(1.3 * t), 0.1 * t);
    gt.push_back(pose_at(50.0 + t, p));
    est.push_back(pose_at(50.0 + t - 0.5, 0.5 * p));  // half size, clock 0.5 s behind
  }
  write_precise_tum(dir / "gt.txt", gt);
  write_precise_tum(dir / "est.txt", est);
  const std::string g = (dir / "gt.txt").string();
  const std::string e = (dir / "est.txt").string();
  const CliRun r = slam_eval(dir, {g, e, "--json", "--offset", "0.5", "--scale=2", "--rpe-delta",
                                   "2", "--max-difference", "0.01"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_LT(j["ate"]["rmse"].get<double>(), 1e-9);
  EXPECT_LT(j["rpe"]["trans_rmse"].get<double>(), 1e-9);
  EXPECT_EQ(j["rpe"]["delta_s"], 2.0);
  EXPECT_EQ(j["options"]["max_difference_s"], 0.01);
  const CliRun sim3 = slam_eval(dir, {g, e, "--json", "--offset", "0.5", "--align", "sim3"});
  ASSERT_EQ(sim3.exit_code, 0) << sim3.err;
  const auto js = nlohmann::json::parse(sim3.out);
  EXPECT_NEAR(js["alignment"]["scale"].get<double>(), 2.0, 1e-9);
  EXPECT_EQ(js["alignment"]["kind"], "sim3");
}

TEST(SlamEvalCliTest, PlotWritesAWellFormedSvg) {
  TempDir dir;
  const auto svg_path = dir / "plot.svg";
  const CliRun r =
      slam_eval(dir, {kFixtures + "/square_groundtruth.txt", kFixtures + "/square_estimate.txt",
                      "--plot", svg_path.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("plot written to " + svg_path.string()), std::string::npos);
  const std::string svg = read_text(svg_path);
  EXPECT_EQ(xml_problem(svg), "");
  EXPECT_NE(svg.find("<polyline class=\"groundtruth\""), std::string::npos);
  EXPECT_NE(svg.find("<polyline class=\"estimate\""), std::string::npos);
  EXPECT_NE(svg.find("<path class=\"errors\""), std::string::npos);
  EXPECT_NE(svg.find("square_estimate.txt vs square_groundtruth.txt"), std::string::npos);
  EXPECT_NE(svg.find("ATE RMSE 0.3162 m"), std::string::npos);
}

TEST(SlamEvalCliTest, ErrorsFileGivesEachPairInTheGroundTruthFrame) {
  // The estimate is the ground truth in another frame, one pose pushed 0.2 m along +y (ground
  // truth frame): the file lists every pair once, in the ground truth's frame, and that pose's
  // error is where the push put it (less what the alignment spreads over all poses).
  TempDir dir;
  std::vector<api::StampedPose> gt;
  std::vector<api::StampedPose> est;
  for (int i = 0; i < 100; ++i) {
    const double a = 2.0 * std::numbers::pi * i / 100;
    gt.push_back(pose_at(10.0 + 0.1 * i, Eigen::Vector3d(3.0 * std::cos(a), 2.0 * std::sin(a), 0.2)));
    est.push_back(gt.back());
  }
  est[40].p.y() += 0.2;
  write_precise_tum(dir / "gt.txt", gt);
  write_precise_tum(dir / "est.txt", moved(est, some_rigid_transform()));
  const auto errors_path = dir / "errors.txt";
  const CliRun r = slam_eval(dir, {(dir / "gt.txt").string(), (dir / "est.txt").string(), "--json",
                                   "--errors", errors_path.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  std::istringstream lines(read_text(errors_path));
  std::string line;
  ASSERT_TRUE(std::getline(lines, line));
  EXPECT_EQ(line, "# t gt_x gt_y gt_z est_x est_y est_z error_m");
  int n = 0;
  double sum_sq = 0.0;
  while (std::getline(lines, line)) {
    std::istringstream row(line);
    double t = 0, gx = 0, gy = 0, gz = 0, ex = 0, ey = 0, ez = 0, e = 0;
    ASSERT_TRUE(row >> t >> gx >> gy >> gz >> ex >> ey >> ez >> e) << line;
    EXPECT_NEAR(t, gt[n].t.seconds(), 1e-9);
    EXPECT_NEAR(gx, gt[n].p.x(), 1e-6);
    EXPECT_NEAR(gy, gt[n].p.y(), 1e-6);
    EXPECT_NEAR(e, std::hypot(ex - gx, ey - gy, ez - gz), 2e-6);
    if (n == 40) {
      EXPECT_NEAR(ey - gy, 0.2, 0.01) << line;  // the push, in the ground truth's frame
    } else {
      EXPECT_LT(e, 0.01) << line;
    }
    sum_sq += e * e;
    ++n;
  }
  EXPECT_EQ(n, 100);
  EXPECT_NEAR(std::sqrt(sum_sq / n), j["ate"]["rmse"].get<double>(), 1e-6);
}

TEST(SlamEvalCliTest, UnwritableErrorsFileExitsOneNamingIt) {
  TempDir dir;
  const std::string bad = (dir / "no-such-dir" / "errors.txt").string();
  const CliRun r = slam_eval(dir, {kFixtures + "/square_groundtruth.txt",
                                   kFixtures + "/square_estimate.txt", "--errors", bad});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("slam_eval: cannot write " + bad), std::string::npos) << r.err;
}

TEST(SlamEvalCliTest, MissingFileExitsOne) {
  TempDir dir;
  const CliRun r = slam_eval(dir, {kFixtures + "/square_groundtruth.txt", "/nonexistent/est.txt"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(r.out.empty());
  EXPECT_NE(r.err.find("slam_eval: /nonexistent/est.txt: cannot open file"), std::string::npos)
      << r.err;
}

TEST(SlamEvalCliTest, MalformedLineExitsOneNamingFileAndLine) {
  TempDir dir;
  const CliRun r =
      slam_eval(dir, {kFixtures + "/square_groundtruth.txt", kFixtures + "/malformed.txt"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("slam_eval: " + kFixtures + "/malformed.txt:5:"), std::string::npos)
      << r.err;
}

TEST(SlamEvalCliTest, NoOverlapExitsOne) {
  TempDir dir;
  std::vector<api::StampedPose> later;
  for (int i = 0; i < 10; ++i) later.push_back(pose_at(500.0 + i, {1.0 * i, 0, 0}));
  write_precise_tum(dir / "later.txt", later);
  const CliRun r =
      slam_eval(dir, {kFixtures + "/square_groundtruth.txt", (dir / "later.txt").string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(r.out.empty());
  EXPECT_NE(r.err.find("slam_eval: only 0 pose pairs associate"), std::string::npos) << r.err;
}

TEST(SlamEvalCliTest, EmptyFileExitsOne) {
  TempDir dir;
  { std::ofstream(dir / "empty.txt") << "# nothing\n"; }
  const CliRun r =
      slam_eval(dir, {(dir / "empty.txt").string(), kFixtures + "/square_estimate.txt"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("slam_eval: "), std::string::npos);
}

TEST(SlamEvalCliTest, UsageErrorsExitTwo) {
  TempDir dir;
  const std::string g = kFixtures + "/square_groundtruth.txt";
  const std::string e = kFixtures + "/square_estimate.txt";
  const std::vector<std::vector<std::string>> bad = {
      {g, e, "--frobnicate"},            // unknown flag
      {g, e, "--rpe-delta"},             // missing argument
      {g, e, "--rpe-delta", "one"},      // bad number
      {g, e, "--max-difference", "-1"},  // out of range
      {g, e, "--scale", "0"},
      {g, e, "--scale", "nan"},
      {g, e, "--align", "affine"},
      {g, e, "--plot-plane", "xw"},
      {g, e, "--errors"},
      {g, e, "--errors="},
      {g, e, "--json=yes"},
      {g},        // one file
      {g, e, e},  // three files
  };
  for (const auto& args : bad) {
    const CliRun r = slam_eval(dir, args);
    EXPECT_EQ(r.exit_code, 2) << args.back();
    EXPECT_EQ(r.err.rfind("slam_eval: ", 0), 0u) << r.err;
    EXPECT_TRUE(r.out.empty());
  }
}

TEST(SlamEvalCliTest, HelpExitsZero) {
  TempDir dir;
  const CliRun r = slam_eval(dir, {"--help"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("usage: slam_eval GROUNDTRUTH.txt ESTIMATE.txt"), std::string::npos);
}

TEST(SlamEvalCliTest, ShortEstimateReportsRpeAsNullAndStillSucceeds) {
  TempDir dir;
  std::vector<api::StampedPose> gt;
  for (int i = 0; i < 100; ++i)
    gt.push_back(pose_at(10.0 + 0.05 * i, {std::cos(0.1 * i), std::sin(0.1 * i), 0}));
  const std::vector<api::StampedPose> est(gt.begin(), gt.begin() + 12);  // 0.55 s
  write_precise_tum(dir / "gt.txt", gt);
  write_precise_tum(dir / "est.txt", est);
  const CliRun r =
      slam_eval(dir, {(dir / "gt.txt").string(), (dir / "est.txt").string(), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["rpe"].is_null());
  EXPECT_NE(j["rpe_unavailable_reason"].get<std::string>().find("spans 0.55 s"), std::string::npos);
}

}  // namespace
}  // namespace slam::eval
