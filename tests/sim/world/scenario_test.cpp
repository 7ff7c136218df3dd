#include "sim/scenario.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "sim/live_world.hpp"
#include "sim/path.hpp"
#include "sim/recorder.hpp"
#include "slam/io/dataset.hpp"
#include "slam/io/sensor_files.hpp"
#include "slam/io/trajectory.hpp"

namespace sim {
namespace {

namespace fs = std::filesystem;

// Radius of the disc that covers the robot's 0.46 x 0.48 m footprint.
constexpr double kRobotRadius = 0.34;

std::vector<std::string> world_scenarios() {
  std::vector<std::string> out;
  for (const auto& s : scenario_catalog()) {
    if (s.name != "follow") out.push_back(s.name);
  }
  return out;
}

TEST(ScenarioTest, CatalogHasThePapersDataPackages) {
  for (const char* name : {"in_ge_quad", "in_ge_splay", "in_ge_twist", "in_sp_quad", "in_sp_splay",
                           "in_sp_twist", "in_sp_slip", "od_spacious", "od_cuboid", "od_3D",
                           "dyn_person", "dyn_car", "snow_road", "follow"}) {
    bool found = false;
    for (const auto& s : scenario_catalog()) found = found || s.name == name;
    EXPECT_TRUE(found) << name;
  }
}

TEST(ScenarioTest, EveryPathIsFeasibleAndKeepsClearOfObstacles) {
  for (const auto& name : world_scenarios()) {
    const Scenario s = make_scenario(name, {});
    EXPECT_GE(s.duration_s, 25.0) << name;
    EXPECT_LE(s.duration_s, 135.0) << name;
    const ReferencePath path(s.path);
    const FeasibilityReport f = check_feasibility(path, s.world_options.robot);
    EXPECT_TRUE(f.feasible) << name << ": " << f.summary();
    double worst = 1e9;
    for (const auto& p : s.path) {
      const api::Time t = s.world_options.start_time + p.t_s;
      worst = std::min(worst, s.world->scene.clearance({p.x_m, p.y_m}, t));
    }
    EXPECT_GT(worst, kRobotRadius) << name << ": the path passes " << worst << " m from an obstacle";
  }
}

TEST(ScenarioTest, LoopsReturnToTheirStart) {
  for (const char* name : {"in_ge_quad", "in_ge_splay", "in_ge_twist", "in_sp_slip", "od_spacious",
                           "od_cuboid", "od_3D"}) {
    const Scenario s = make_scenario(name, {});
    const PlanarPose& a = s.path.front();
    const PlanarPose& b = s.path.back();
    EXPECT_LT(std::hypot(a.x_m - b.x_m, a.y_m - b.y_m), 0.02) << name;
    EXPECT_LT(std::abs(std::remainder(a.yaw_rad - b.yaw_rad, 2 * M_PI)), 0.02) << name;
  }
}

TEST(ScenarioTest, Od3DClimbsThreeMetresAndComesBack) {
  const Scenario s = make_scenario("od_3D", {});
  const fs::path dir = fs::temp_directory_path() / "robotd_od3d";
  fs::remove_all(dir);
  RecordOptions ro;
  ro.images = false;
  record_scenario(s, dir, ro);
  const auto gt = slam::io::read_tum_trajectory(dir / "groundtruth_body.txt");
  double top = 0.0, steepest = 0.0;
  for (const auto& p : gt) {
    top = std::max(top, p.p.z());
    const Eigen::Quaterniond q(p.q_xyzw[3], p.q_xyzw[0], p.q_xyzw[1], p.q_xyzw[2]);
    steepest = std::max(steepest, std::asin(std::abs((q * Eigen::Vector3d::UnitX()).z())));
  }
  EXPECT_NEAR(top, 3.0, 1e-6);
  EXPECT_NEAR(steepest, std::atan(0.1), 1e-3);  // the 10% incline
  EXPECT_LT(gt.back().p.z(), 1e-9);            // back down
  fs::remove_all(dir);
}

// in_alias: the path goes through every one of its identical rooms, passes look-alike poses (the
// same pose relative to another room, same heading) and revisits the first room as it first saw
// it, more than 30 s later.
TEST(ScenarioTest, AliasPathRevisitsTheFirstRoomAndPassesItsLookAlikes) {
  const Scenario s = make_scenario("in_alias", {});
  EXPECT_GE(s.duration_s, 50.0);
  EXPECT_LE(s.duration_s, 75.0);
  constexpr double kPitch = render::AliasWorldOptions::kRoomPitchM;
  std::array<bool, 3> visited{};
  int revisits = 0;
  std::array<int, 3> look_alikes{};  // poses in room k at the pose of an earlier room-0 pose
  for (const PlanarPose& late : s.path) {
    const int room = static_cast<int>(std::floor(late.x_m / kPitch));
    ASSERT_GE(room, 0);
    ASSERT_LT(room, 3);
    visited[static_cast<std::size_t>(room)] = true;
    for (const PlanarPose& early : s.path) {
      if (early.t_s > late.t_s - 10.0) break;
      if (early.x_m >= kPitch) continue;
      const double dyaw = std::abs(std::remainder(late.yaw_rad - early.yaw_rad, 2 * M_PI));
      const double dx = late.x_m - room * kPitch - early.x_m, dy = late.y_m - early.y_m;
      if (std::hypot(dx, dy) > 0.02 || dyaw > 0.02) continue;
      ++look_alikes[static_cast<std::size_t>(room)];
      if (room == 0 && late.t_s - early.t_s > 30.0) ++revisits;
    }
  }
  EXPECT_TRUE(visited[0] && visited[1] && visited[2]);
  EXPECT_GT(revisits, 100);  // poses at 100 Hz: over a second of revisit
  EXPECT_GT(look_alikes[1], 100);
  EXPECT_GT(look_alikes[2], 100);
}

TEST(ScenarioTest, SnowRoadSpinsAndSkidsTheWheelsOnItsOwn) {
  // No forced events: the slips come from accelerating and braking beyond the snow's traction.
  const Scenario s = make_scenario("snow_road", {});
  EXPECT_TRUE(s.world_options.slip_events.empty());
  const fs::path dir = fs::temp_directory_path() / "robotd_snow";
  fs::remove_all(dir);
  RecordOptions ro;
  ro.images = false;
  const RecordReport r = record_scenario(s, dir, ro);
  EXPECT_GE(r.slip_intervals, 3u);
  const auto slips = slam::io::read_slip_intervals(dir / "slip.txt");
  ASSERT_EQ(slips.size(), r.slip_intervals);
  for (const auto& slip : slips) {
    EXPECT_EQ(slip.wheel, api::SlipInterval::Wheel::kBoth);  // driving straight: both wheels
    EXPECT_GT(api::seconds_between(slip.t_end, slip.t_start), 0.1);
  }
  fs::remove_all(dir);
}

TEST(ScenarioTest, SlipScenarioInjectsSixSlips) {
  const Scenario s = make_scenario("in_sp_slip", {});
  EXPECT_EQ(s.world_options.slip_events.size(), 6u);
  for (const auto& e : s.world_options.slip_events) EXPECT_LT(e.t_end_s, s.duration_s);
}

TEST(ScenarioTest, UnknownNameListsTheKnownOnes) {
  try {
    make_scenario("in_ge_circle", {});
    FAIL() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("in_ge_quad"), std::string::npos) << e.what();
  }
  EXPECT_THROW(make_scenario("follow", {}), std::invalid_argument);  // no trajectory
  EXPECT_THROW(parse_style("glossy"), std::invalid_argument);
}

TEST(ScenarioTest, FollowReportsARecordedPathBeyondTheRobotsLimits) {
  const fs::path file = fs::path(ROBOT_SHARED_DATA_DIR) / "trajectories/openloris_cafe1-1.txt";
  if (!fs::exists(file)) GTEST_SKIP() << "shared data not found at " << file;
  ScenarioOptions o;
  o.follow_trajectory = slam::io::read_tum_trajectory(file);
  // The same run played three times faster.
  for (auto& p : o.follow_trajectory) {
    p.t = api::Time::from_ns(o.follow_trajectory.front().t.ns() + (p.t.ns() - o.follow_trajectory.front().t.ns()) / 3);
  }
  const Scenario s = make_scenario("follow", o);
  const FeasibilityReport f = check_feasibility(ReferencePath(s.path), s.world_options.robot);
  EXPECT_FALSE(f.feasible);
  const fs::path dir = fs::temp_directory_path() / "robotd_follow_fast";
  fs::remove_all(dir);
  RecordOptions ro;
  ro.images = false;
  try {
    record_scenario(s, dir, ro);
    FAIL() << "recorded an infeasible path";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("exceeds the robot's limits"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir));
}

TEST(ScenarioTest, FollowDrivesARealRobotTrajectory) {
  const fs::path file = fs::path(ROBOT_SHARED_DATA_DIR) / "trajectories/openloris_cafe1-1.txt";
  if (!fs::exists(file)) GTEST_SKIP() << "shared data not found at " << file;
  ScenarioOptions o;
  o.follow_trajectory = slam::io::read_tum_trajectory(file);
  const Scenario s = make_scenario("follow", o);
  const ReferencePath path(s.path);
  const FeasibilityReport f = check_feasibility(path, s.world_options.robot);
  EXPECT_TRUE(f.feasible) << f.summary();
  const double recorded = api::seconds_between(o.follow_trajectory.back().t, o.follow_trajectory.front().t);
  EXPECT_GE(s.duration_s, recorded + 2.0);  // 2 s standing still first, lead-in and lead-out
  EXPECT_LT(s.duration_s, recorded + 12.0);
  // The recorded poses are driven as they are.
  const auto& p = o.follow_trajectory[o.follow_trajectory.size() / 2];
  bool found = false;
  for (const auto& q : s.path) found = found || (std::abs(q.x_m - p.p.x()) < 1e-9 && std::abs(q.y_m - p.p.y()) < 1e-9);
  EXPECT_TRUE(found);
}

// A scenario cut short so tests stay fast.
Scenario short_scenario(const char* name, double seconds) {
  Scenario s = make_scenario(name, {});
  s.duration_s = seconds;
  return s;
}

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(RecorderTest, RecordsADatasetTheReaderReplays) {
  const fs::path dir = fs::temp_directory_path() / "robotd_recorder_test";
  fs::remove_all(dir);
  RecordOptions ro;
  const RecordReport r = record_scenario(short_scenario("in_sp_slip", 9.5), dir, ro);
  EXPECT_NEAR(static_cast<double>(r.frames), 9.5 * 30, 2);
  EXPECT_NEAR(static_cast<double>(r.imu_samples), 9.5 * 200, 2);
  EXPECT_EQ(r.slip_intervals, 1u);  // of the six, only the first (8-9 s) is before the cut
  EXPECT_LT(r.max_tracking_error_m, 0.15);

  slam::io::DatasetPlayer player(dir);
  std::size_t frames = 0, imu = 0, wheels = 0;
  while (auto s = player.next()) {
    if (auto* f = std::get_if<api::ImageFrame>(&*s)) {
      ++frames;
      EXPECT_EQ(f->color.width, 640);
      EXPECT_EQ(f->depth.format, api::PixelFormat::kDepthU16);
    } else if (std::holds_alternative<api::ImuSample>(*s)) {
      ++imu;
    } else {
      ++wheels;
    }
  }
  EXPECT_EQ(frames, r.frames);
  EXPECT_EQ(imu, r.imu_samples);
  EXPECT_EQ(wheels, r.wheel_samples);
  const auto gt = player.ground_truth(slam::io::GroundTruthFrame::kBody);
  ASSERT_TRUE(gt);
  EXPECT_EQ(gt->poses.size(), r.ground_truth_poses);
  ASSERT_EQ(player.slip_intervals().size(), 1u);
  EXPECT_EQ(player.slip_intervals()[0].wheel, api::SlipInterval::Wheel::kLeft);
  EXPECT_NEAR(player.calibration().camera.fx, 615.0, 1e-12);
  fs::remove_all(dir);
}

TEST(RecorderTest, SameSeedSameBytes) {
  const fs::path a = fs::temp_directory_path() / "robotd_recorder_a";
  const fs::path b = fs::temp_directory_path() / "robotd_recorder_b";
  fs::remove_all(a);
  fs::remove_all(b);
  RecordOptions ro;
  const Scenario s = short_scenario("in_ge_quad", 3.0);
  record_scenario(s, a, ro);
  record_scenario(s, b, ro);
  std::size_t compared = 0;
  for (const auto& entry : fs::recursive_directory_iterator(a)) {
    if (!entry.is_regular_file()) continue;
    const fs::path rel = fs::relative(entry.path(), a);
    EXPECT_EQ(read_file(entry.path()), read_file(b / rel)) << rel;
    ++compared;
  }
  EXPECT_GT(compared, 100u);  // 90 color + 90 depth images and the text files
  fs::remove_all(a);
  fs::remove_all(b);
}

TEST(RecorderTest, ContactSheetIsWritten) {
  const fs::path png = fs::temp_directory_path() / "robotd_contact_sheet.png";
  fs::remove(png);
  write_contact_sheet(short_scenario("dyn_person", 20.0), png, 15.0);
  EXPECT_GT(fs::file_size(png), 50'000u);
  fs::remove(png);
}

TEST(LiveWorldTest, CommandsMoveTheRobotAndSensorsFlow) {
  LiveWorldOptions o;
  std::size_t frames = 0, imu = 0, wheels = 0;
  LiveCallbacks cb;
  cb.on_frame = [&](const api::ImageFrame& f) {
    ++frames;
    EXPECT_FALSE(f.depth.empty());
  };
  cb.on_imu = [&](const api::ImuSample&) { ++imu; };
  cb.on_wheels = [&](const api::WheelSample&) { ++wheels; };
  LiveWorld live(o, cb);
  const api::StampedPose start = live.ground_truth();
  live.advance_to(1.0);
  EXPECT_LT((live.ground_truth().p - start.p).norm(), 1e-9);  // no command: stands still
  live.set_wheel_speeds(4.0, 4.0);
  live.advance_to(3.0);
  EXPECT_GT((live.ground_truth().p - start.p).norm(), 0.4);
  EXPECT_NEAR(static_cast<double>(frames), 90, 2);
  EXPECT_NEAR(static_cast<double>(imu), 600, 2);
  EXPECT_NEAR(static_cast<double>(wheels), 300, 2);
}

TEST(LiveWorldTest, RunsOnItsOwnThreadInRealTime) {
  LiveWorldOptions o;
  o.render = false;
  LiveWorld live(o, {});
  live.start();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  live.stop();
  // Paced: unpaced, the world would cover minutes of sim time in 0.3 s. Loose bounds, since a
  // loaded machine may lag; this checks pacing, not speed.
  EXPECT_GT(live.time_s(), 0.05);
  EXPECT_LT(live.time_s(), 1.5);
}

}  // namespace
}  // namespace sim
