#include "slam/planes/manhattan.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "slam/geometry/so3.hpp"

namespace slam::planes {
namespace {

constexpr double kDeg = M_PI / 180.0;

// A direction within `noise_rad` (Gaussian per component of the tangent perturbation) of `axis`,
// with a random sign.
Eigen::Vector3d jitter(const Eigen::Vector3d& axis, double noise_rad, std::mt19937& rng) {
  std::normal_distribution<double> G(0.0, noise_rad);
  const Eigen::Matrix<double, 3, 2> B = tangent_basis(axis);
  Eigen::Vector3d d = (axis + B.col(0) * G(rng) + B.col(1) * G(rng)).normalized();
  return (rng() & 1) ? d : Eigen::Vector3d(-d);
}

struct Room {
  std::vector<WeightedDirection> lines, normals;
};

// Lines along the three axes of R (counts per axis), `outliers` random directions, and plane
// normals along the given axes.
Room make_room(const Eigen::Matrix3d& R, std::array<int, 3> lines_per_axis, int outliers,
               std::vector<int> plane_axes, std::uint32_t seed, double noise_rad = 1.5 * kDeg) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> len(0.2, 1.5);
  std::normal_distribution<double> G(0.0, 1.0);
  Room room;
  for (int k = 0; k < 3; ++k)
    for (int i = 0; i < lines_per_axis[k]; ++i)
      room.lines.push_back({jitter(R.col(k), noise_rad, rng), len(rng)});
  for (int i = 0; i < outliers; ++i)
    room.lines.push_back({Eigen::Vector3d(G(rng), G(rng), G(rng)).normalized(), len(rng)});
  for (int k : plane_axes) room.normals.push_back({jitter(R.col(k), 0.3 * kDeg, rng), 30.0});
  return room;
}

bool is_signed_permutation(const Eigen::Matrix3d& R, double tol_rad) {
  return rotation_angle_rad(closest_axis_relabelling(R, Eigen::Matrix3d::Identity()),
                            Eigen::Matrix3d::Identity()) < tol_rad;
}

TEST(ManhattanFrame, AxisAlignedRoomIsIdentityUpToPermutation) {
  const Room room = make_room(Eigen::Matrix3d::Identity(), {25, 20, 15}, 20, {0, 1, 2}, 1);
  const auto mf = estimate_manhattan_frame(room.lines, room.normals);
  ASSERT_TRUE(mf.has_value());
  EXPECT_TRUE(is_signed_permutation(mf->R_camera_manhattan, 0.5 * kDeg))
      << mf->R_camera_manhattan;
  EXPECT_NEAR(mf->R_camera_manhattan.determinant(), 1.0, 1e-12);
  EXPECT_TRUE((mf->R_camera_manhattan.transpose() * mf->R_camera_manhattan)
                  .isApprox(Eigen::Matrix3d::Identity(), 1e-12));
  EXPECT_EQ(mf->supported_axes, 3);
  EXPECT_EQ(mf->plane_inliers, 3);
  // Inliers: the 60 axis lines (noise 1.5 deg is well inside 6 deg) and maybe a few outliers.
  EXPECT_GE(mf->line_inliers, 60);
  EXPECT_LE(mf->line_inliers, 60 + 8);
  EXPECT_LT(mf->residual_rad, 3.0 * kDeg);
  EXPECT_GT(mf->residual_rad, 0.0);
  // Sorted by support weight; counts add up.
  EXPECT_GE(mf->support_weight[0], mf->support_weight[1]);
  EXPECT_GE(mf->support_weight[1], mf->support_weight[2]);
  EXPECT_EQ(mf->support_count[0] + mf->support_count[1] + mf->support_count[2],
            mf->line_inliers + mf->plane_inliers);
}

TEST(ManhattanFrame, RotatedRoomGivesTheRotation) {
  for (std::uint32_t seed = 1; seed <= 10; ++seed) {
    std::mt19937 rng(100 + seed);
    std::normal_distribution<double> G(0.0, 1.0);
    const Eigen::Matrix3d R_true =
        geometry::SO3::exp(Eigen::Vector3d(G(rng), G(rng), G(rng))).matrix();
    const Room room = make_room(R_true, {30, 18, 10}, 25, {2, 0}, seed);
    const auto mf = estimate_manhattan_frame(room.lines, room.normals);
    ASSERT_TRUE(mf.has_value()) << "seed " << seed;
    const Eigen::Matrix3d R = closest_axis_relabelling(mf->R_camera_manhattan, R_true);
    EXPECT_LT(rotation_angle_rad(R, R_true), 1.0 * kDeg) << "seed " << seed;
  }
}

TEST(ManhattanFrame, SvdMakesNonOrthogonalDirectionsOrthogonal) {
  // Axes 3 deg off orthogonal (x and y tilted toward each other): the result is a rotation
  // midway, as the paper's SVD correction.
  std::vector<WeightedDirection> lines;
  const Eigen::Vector3d a = Eigen::AngleAxisd(1.5 * kDeg, Eigen::Vector3d::UnitZ()) *
                            Eigen::Vector3d::UnitX();
  const Eigen::Vector3d b = Eigen::AngleAxisd(-1.5 * kDeg, Eigen::Vector3d::UnitZ()) *
                            Eigen::Vector3d::UnitY();
  for (int i = 0; i < 10; ++i) {
    lines.push_back({a, 1.0});
    lines.push_back({b, 1.0});
    lines.push_back({Eigen::Vector3d::UnitZ(), 1.0});
  }
  const auto mf = estimate_manhattan_frame(lines, {});
  ASSERT_TRUE(mf.has_value());
  EXPECT_LT(rotation_angle_rad(closest_axis_relabelling(mf->R_camera_manhattan,
                                                        Eigen::Matrix3d::Identity()),
                               Eigen::Matrix3d::Identity()),
            1e-9);
  // Weighted RMS over 20 lines 1.5 deg off and 10 exact ones.
  EXPECT_NEAR(mf->residual_rad, 1.5 * kDeg * std::sqrt(2.0 / 3.0), 1e-9);
}

TEST(ManhattanFrame, TwoAxesAreEnoughOneIsNot) {
  const Eigen::Matrix3d R_true =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  // Lines along two axes only: supported, third axis = their cross product.
  const Room two = make_room(R_true, {20, 20, 0}, 5, {}, 3);
  const auto mf = estimate_manhattan_frame(two.lines, two.normals);
  ASSERT_TRUE(mf.has_value());
  EXPECT_EQ(mf->supported_axes, 2);
  EXPECT_LE(mf->support_count[2], 1);
  EXPECT_LT(rotation_angle_rad(closest_axis_relabelling(mf->R_camera_manhattan, R_true), R_true),
            1.0 * kDeg);
  // One axis (lines along x and a floor normal along x too): nothing.
  const Room one = make_room(R_true, {30, 0, 0}, 0, {0}, 4);
  EXPECT_FALSE(estimate_manhattan_frame(one.lines, one.normals).has_value());
  // Nothing at all, or garbage directions.
  EXPECT_FALSE(estimate_manhattan_frame({}, {}).has_value());
  std::vector<WeightedDirection> junk = {{Eigen::Vector3d::Zero(), 1.0},
                                         {Eigen::Vector3d(NAN, 0, 0), 1.0},
                                         {Eigen::Vector3d::UnitX(), -1.0}};
  EXPECT_FALSE(estimate_manhattan_frame(junk, {}).has_value());
  // Two directions 40 deg apart are not orthogonal.
  std::vector<WeightedDirection> skew;
  for (int i = 0; i < 10; ++i) {
    skew.push_back({Eigen::Vector3d::UnitX(), 1.0});
    skew.push_back({Eigen::AngleAxisd(40 * kDeg, Eigen::Vector3d::UnitZ()) *
                        Eigen::Vector3d::UnitX(), 1.0});
  }
  EXPECT_FALSE(estimate_manhattan_frame(skew, {}).has_value());
}

TEST(ManhattanFrame, PlaneNormalsAloneGiveTheFrame) {
  // Floor and one wall (as the robot often sees them): the frame from two normals.
  const Eigen::Matrix3d R_true =
      Eigen::AngleAxisd(-0.6, Eigen::Vector3d::UnitX()).toRotationMatrix();
  std::vector<Plane> planes(3);
  planes[0].normal = R_true.col(1);
  planes[0].inlier_count = 20000;
  planes[1].normal = -R_true.col(2);
  planes[1].inlier_count = 8000;
  planes[2].normal = -R_true.col(2);  // a second wall, parallel
  planes[2].inlier_count = 3000;
  const auto dirs = plane_normal_directions(planes);
  ASSERT_EQ(dirs.size(), 3u);
  EXPECT_NEAR(dirs[0].weight, std::sqrt(20000.0), 1e-9);
  ManhattanOptions opt;
  opt.min_axis_support = 1;
  const auto mf = estimate_manhattan_frame({}, dirs, opt);
  ASSERT_TRUE(mf.has_value());
  EXPECT_EQ(mf->supported_axes, 2);
  EXPECT_LT(rotation_angle_rad(closest_axis_relabelling(mf->R_camera_manhattan, R_true), R_true),
            1e-6);
  // With the default (2 supporting directions per axis) the floor alone is not enough.
  EXPECT_FALSE(estimate_manhattan_frame({}, dirs).has_value());
}

TEST(ManhattanFrame, ClosestAxisRelabellingUndoesEveryPermutation) {
  const Eigen::Matrix3d R_ref =
      Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.3, -1, 0.2).normalized()).toRotationMatrix();
  const Eigen::Matrix3d small =
      Eigen::AngleAxisd(2 * kDeg, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
  int tested = 0;
  std::array<int, 3> perm = {0, 1, 2};
  do {
    for (int signs = 0; signs < 8; ++signs) {
      Eigen::Matrix3d P = Eigen::Matrix3d::Zero();
      for (int c = 0; c < 3; ++c) P(perm[c], c) = (signs >> c) & 1 ? -1.0 : 1.0;
      if (P.determinant() < 0.0) continue;
      const Eigen::Matrix3d R_new = small * R_ref * P;  // the same frame, relabelled, moved 2 deg
      const Eigen::Matrix3d R = closest_axis_relabelling(R_new, R_ref);
      EXPECT_TRUE(R.isApprox(small * R_ref, 1e-12));
      EXPECT_NEAR(rotation_angle_rad(R, R_ref), 2 * kDeg, 1e-9);
      ++tested;
    }
  } while (std::next_permutation(perm.begin(), perm.end()));
  EXPECT_EQ(tested, 24);
}

TEST(ManhattanFrame, AlignToReferencePermutesSupportAlong) {
  const Room room = make_room(Eigen::Matrix3d::Identity(), {30, 15, 5}, 0, {}, 6);
  const auto mf = estimate_manhattan_frame(room.lines, room.normals);
  ASSERT_TRUE(mf.has_value());
  // Reference with axes z, x, y: the aligned frame's column 0 is the z axis (5 lines).
  Eigen::Matrix3d R_ref;
  R_ref.col(0) = Eigen::Vector3d::UnitZ();
  R_ref.col(1) = Eigen::Vector3d::UnitX();
  R_ref.col(2) = Eigen::Vector3d::UnitY();
  const ManhattanFrame a = align_to_reference(*mf, R_ref);
  EXPECT_LT(rotation_angle_rad(a.R_camera_manhattan, R_ref), 1.0 * kDeg);
  EXPECT_EQ(a.support_count[0], 5);
  EXPECT_EQ(a.support_count[1], 30);
  EXPECT_EQ(a.support_count[2], 15);
}

TEST(RotationAngle, KnownAngles) {
  const Eigen::Matrix3d A = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()).toRotationMatrix();
  EXPECT_NEAR(rotation_angle_rad(Eigen::Matrix3d::Identity(), A), 0.3, 1e-12);
  const Eigen::Matrix3d B = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  EXPECT_NEAR(rotation_angle_rad(Eigen::Matrix3d::Identity(), B), M_PI, 1e-9);
  const Eigen::Matrix3d C = Eigen::AngleAxisd(1e-8, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_NEAR(rotation_angle_rad(Eigen::Matrix3d::Identity(), C), 1e-8, 1e-14);
}

}  // namespace
}  // namespace slam::planes
