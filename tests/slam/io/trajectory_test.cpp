#include "slam/io/trajectory.hpp"

#include <gtest/gtest.h>

#include "slam/io/text_table.hpp"
#include "test_util.hpp"

namespace slam::io {
namespace {

using testing::expect_error_containing;
using testing::fixture;

TEST(IoTrajectory, RepeatedStampsLastWinsAndOutOfOrderIsSorted) {
  TrajectoryReadReport report;
  const auto poses = read_tum_trajectory(fixture("trajectory_repeated.txt"), &report);
  ASSERT_EQ(poses.size(), 4u);
  EXPECT_EQ(report.poses, 4u);
  EXPECT_EQ(report.repeated_stamps, 1u);
  EXPECT_EQ(report.out_of_order, 1u);
  const double expected_x[] = {0.0, 3.0, 2.0, 4.0};  // stamps 1, 1.5, 2 (the later line), 3
  for (std::size_t i = 0; i < poses.size(); ++i) {
    EXPECT_EQ(poses[i].p.x(), expected_x[i]) << i;
    if (i > 0) {
      EXPECT_LT(poses[i - 1].t, poses[i].t);
    }
  }
  EXPECT_EQ(poses[1].t, api::Time::from_ns(1'500'000'000));
}

TEST(IoTrajectory, NonUnitQuaternionIsAnErrorWithFileAndLine) {
  expect_error_containing([] { read_tum_trajectory(fixture("trajectory_nonunit.txt")); },
                          "trajectory_nonunit.txt:2: quaternion is not unit length");
}

TEST(IoTrajectory, EmptyFileIsAnError) {
  expect_error_containing([] { read_tum_trajectory(fixture("trajectory_empty.txt")); },
                          "no poses in file");
}

TEST(IoTrajectory, MissingFileIsAnError) {
  expect_error_containing([] { read_tum_trajectory(fixture("absent.txt")); }, "cannot open file");
}

TEST(IoTrajectory, WriteThenReadRoundTrips) {
  const testing::TempDir dir;
  std::vector<api::StampedPose> poses(3);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    poses[i].t = api::Time::parse_seconds("1305031102.17530" + std::to_string(i));
    poses[i].p = Eigen::Vector3d(0.1 * static_cast<double>(i), -2.5, 1e-3);
    const Eigen::Vector4d q(0.1, -0.2, 0.3, 0.9 - 0.1 * static_cast<double>(i));
    poses[i].q_xyzw = q.normalized();
  }
  const auto path = dir / "trajectory.txt";
  write_tum_trajectory(path, poses);
  EXPECT_FALSE(std::filesystem::exists(dir / "trajectory.txt.tmp"));
  const auto back = read_tum_trajectory(path);
  ASSERT_EQ(back.size(), poses.size());
  for (std::size_t i = 0; i < poses.size(); ++i) {
    EXPECT_EQ(back[i].t, poses[i].t);  // stamps are exact
    EXPECT_LT((back[i].p - poses[i].p).norm(), 1e-9);
    EXPECT_LT((back[i].q_xyzw - poses[i].q_xyzw).norm(), 2e-9);
  }
}

TEST(IoTrajectory, EurocGroundTruthCsvReordersTheQuaternion) {
  const testing::TempDir dir;
  const auto path = dir / "data.csv";
  testing::write_text(
      path,
      "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], "
      "q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], "
      "b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], "
      "b_a_RS_S_z [m s^-2]\r\n"
      "1403715274302142976,0.878612,2.142470,0.947262,0.060514,-0.828459,-0.058956,-0.553641,"
      "0,0,0,0,0,0,0,0,0\r\n");
  const auto poses = read_euroc_ground_truth(path);
  ASSERT_EQ(poses.size(), 1u);
  EXPECT_EQ(poses[0].t, api::Time::from_ns(1403715274302142976));
  EXPECT_NEAR(poses[0].q_xyzw[0], -0.828459, 1e-5);
  EXPECT_NEAR(poses[0].q_xyzw[3], 0.060514, 1e-5);
}

TEST(IoTrajectory, RealFreiburg2TrajectoryHasRepeatedStamps) {
  const auto path = testing::shared_data("trajectories/rgbd_dataset_freiburg2_xyz.txt");
  if (!std::filesystem::exists(path)) {
    GTEST_SKIP() << "shared data absent: " << path;
  }
  TrajectoryReadReport report;
  const auto poses = read_tum_trajectory(path, &report);
  EXPECT_GT(report.repeated_stamps, 0u);
  EXPECT_GT(poses.size(), 1000u);
  EXPECT_EQ(report.poses, poses.size());
  for (std::size_t i = 1; i < poses.size(); ++i) ASSERT_LT(poses[i - 1].t, poses[i].t);
}

}  // namespace
}  // namespace slam::io
