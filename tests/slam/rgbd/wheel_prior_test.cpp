// The wheel odometry as OMFF's motion prior: poses interpolated by stamp, the body-frame
// information carried into the pose prior's coordinates, and the count of directions a floor
// plane constrains, which must not depend on how far the camera is from the world origin.

#include "wheel_prior.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include "slam/geometry/so3.hpp"
#include "slam/rgbd/pose_optimizer.hpp"

namespace slam::rgbd::internal {
namespace {

using geometry::SO3;

api::StampedPose planar(double t, double x, double y, double yaw) {
  api::StampedPose p;
  p.t = api::Time::from_seconds(t);
  p.p = Eigen::Vector3d(x, y, 0.0);
  p.q_xyzw = Eigen::Vector4d(0.0, 0.0, std::sin(0.5 * yaw), std::cos(0.5 * yaw));
  return p;
}

double yaw_of(const Eigen::Isometry3d& T) { return std::atan2(T.linear()(1, 0), T.linear()(0, 0)); }

TEST(OdometryTrack, InterpolatesBetweenAndExtrapolatesBrieflyPastTheNewestPose) {
  OdometryTrack track(2.0, 0.1);
  EXPECT_FALSE(track.at(api::Time::from_seconds(1.0)));
  track.push(planar(1.00, 0.0, 0.0, 0.0));
  track.push(planar(1.01, 0.004, 0.0, 0.002));
  track.push(planar(1.02, 0.008, 0.0, 0.004));
  const auto mid = track.at(api::Time::from_seconds(1.015));
  ASSERT_TRUE(mid);
  EXPECT_NEAR(mid->translation().x(), 0.006, 1e-9);
  EXPECT_NEAR(yaw_of(*mid), 0.003, 1e-9);
  const auto ahead = track.at(api::Time::from_seconds(1.05));  // 30 ms past: extrapolated
  ASSERT_TRUE(ahead);
  EXPECT_NEAR(ahead->translation().x(), 0.020, 1e-9);
  EXPECT_NEAR(yaw_of(*ahead), 0.010, 1e-9);
  EXPECT_FALSE(track.at(api::Time::from_seconds(1.2)));   // the wheels went quiet
  EXPECT_FALSE(track.at(api::Time::from_seconds(0.99)));  // before the first pose
  track.push(planar(1.02, 9.0, 9.0, 0.0));                // a repeated stamp is ignored
  EXPECT_NEAR(track.at(api::Time::from_seconds(1.02))->translation().x(), 0.008, 1e-12);
}

TEST(OdometryTrack, ForgetsPosesOlderThanItsSpan) {
  OdometryTrack track(0.5, 0.1);
  for (int i = 0; i <= 100; ++i) track.push(planar(1.0 + 0.01 * i, 0.01 * i, 0.0, 0.0));
  EXPECT_FALSE(track.at(api::Time::from_seconds(1.2)));
  EXPECT_TRUE(track.at(api::Time::from_seconds(1.6)));
}

TEST(WheelPrior, BodyInformationIsTightAlongTheWheelsAndLooseInTilt) {
  Eigen::Isometry3d delta = Eigen::Isometry3d::Identity();
  delta.translation().x() = 0.0133;  // 0.4 m/s over one 30 Hz frame
  const WheelMotionNoise n;
  const Mat6 info = body_motion_information(delta, n);
  EXPECT_NEAR(1.0 / std::sqrt(info(0, 0)), n.forward_m + n.forward_per_m * 0.0133, 1e-12);
  EXPECT_NEAR(1.0 / std::sqrt(info(1, 1)), n.lateral_m + n.lateral_per_m * 0.0133, 1e-12);
  EXPECT_NEAR(1.0 / std::sqrt(info(3, 3)), n.tilt_rad, 1e-12);
  EXPECT_NEAR(1.0 / std::sqrt(info(5, 5)), n.yaw_rad, 1e-12);
  EXPECT_EQ(info(0, 1), 0.0);
}

// Perturbing the body by xi_b at the prior must cost xi_b^T Lambda_b xi_b in the prior's own
// error coordinates: the mapping through the camera extrinsics and the world position is right.
TEST(WheelPrior, CameraPriorInformationMatchesTheBodyInformation) {
  Eigen::Isometry3d T_body_camera = Eigen::Isometry3d::Identity();
  // A camera 0.3 m ahead and 0.25 m up, tilted down, optical axis forward (z_cam = x_body).
  Eigen::Matrix3d R_bc;
  R_bc << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  T_body_camera.linear() = R_bc * SO3::exp(Eigen::Vector3d(-0.7, 0.0, 0.0)).matrix();
  T_body_camera.translation() = Eigen::Vector3d(0.3, 0.0, 0.25);
  Eigen::Isometry3d T_world_body = Eigen::Isometry3d::Identity();
  T_world_body.linear() = SO3::exp(Eigen::Vector3d(0.0, 0.0, 2.1)).matrix();
  T_world_body.translation() = Eigen::Vector3d(4.0, -6.0, 0.0);
  const Eigen::Isometry3d T_cw0 = (T_world_body * T_body_camera).inverse();

  Mat6 info_body = Mat6::Zero();
  info_body.diagonal() << 1e5, 4e5, 4e4, 4e4, 3e4, 2.5e5;
  info_body(0, 5) = info_body(5, 0) = 1e4;  // a correlation, to catch a transpose
  const Mat6 info_e = camera_prior_information(info_body, T_body_camera, T_cw0.translation());

  Eigen::Matrix<double, 6, 1> xi_b;
  xi_b << 1e-4, -2e-4, 5e-5, 1e-4, -5e-5, 2e-4;
  Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
  step.linear() = SO3::exp(xi_b.tail<3>()).matrix();
  step.translation() = xi_b.head<3>();  // first order is enough at this size
  const Eigen::Isometry3d T_bw = step * (T_body_camera * T_cw0);
  const Eigen::Isometry3d T_cw = T_body_camera.inverse() * T_bw;
  Eigen::Matrix<double, 6, 1> e;
  e.head<3>() = T_cw.translation() - T_cw0.translation();
  e.tail<3>() = SO3::from_matrix(T_cw.linear() * T_cw0.linear().transpose()).log();
  const double expected = xi_b.dot(info_body * xi_b);
  EXPECT_NEAR(e.dot(info_e * e), expected, 1e-3 * expected);
}

// A floor plane fixes three directions (its distance and the two tilts), wherever the camera is.
TEST(WheelPrior, AFloorPlaneConstrainsThreeDirectionsNearAndFarFromTheOrigin) {
  for (const double far : {0.0, 3.0, 30.0}) {
    Eigen::Isometry3d T_wc = Eigen::Isometry3d::Identity();
    Eigen::Matrix3d R_looking_forward;
    R_looking_forward << 0, 0, 1, -1, 0, 0, 0, -1, 0;
    T_wc.linear() = SO3::exp(Eigen::Vector3d(0, 0, 1.2)).matrix() * R_looking_forward *
                    SO3::exp(Eigen::Vector3d(-0.73, 0, 0)).matrix();
    T_wc.translation() = Eigen::Vector3d(far, -0.5 * far, 0.3);
    const Eigen::Isometry3d T_cw = T_wc.inverse();
    PlaneMatch floor;
    floor.normal_world = Eigen::Vector3d::UnitZ();
    floor.offset_world_m = 0.0;
    floor.normal_camera = T_cw.linear() * floor.normal_world;
    floor.offset_camera_m = floor.offset_world_m + floor.normal_world.dot(T_wc.translation());
    floor.information = Eigen::Matrix3d::Identity() * 1e4;
    PoseProblem p;
    p.camera = {615.0, 615.0, 319.5, 239.5};
    p.planes.push_back(floor);
    const PoseResult r = optimize_pose(p, T_cw, PoseOptimizerOptions{});
    ASSERT_EQ(r.plane_inliers, 1);
    Eigen::SelfAdjointEigenSolver<Mat6> es(camera_frame_information(r.visual_information, T_cw.translation()));
    int constrained = 0;
    for (int i = 0; i < 6; ++i) constrained += es.eigenvalues()(i) >= 1e3 ? 1 : 0;
    EXPECT_EQ(constrained, 3) << "camera " << far << " m out: eigenvalues " << es.eigenvalues().transpose();
  }
}

}  // namespace
}  // namespace slam::rgbd::internal
