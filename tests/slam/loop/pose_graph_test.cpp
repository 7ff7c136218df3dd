// The 4-DoF pose graph: a square driven with a drifting odometry and closed by loop edges is
// pulled back onto the truth; without loops nothing moves; roll and pitch are kept.

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "slam/loop/pose_graph.hpp"

namespace slam::loop {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A 4 m square driven counter-clockwise, `per_side` keyframes a side, ending where it started
// (the last keyframe is one step before the first corner), with a constant small tilt.
std::vector<Eigen::Isometry3d> square_truth(int per_side, double pitch = 0.02, double roll = -0.01) {
  std::vector<Eigen::Isometry3d> poses;
  const double side = 4.0;
  for (int s = 0; s < 4; ++s) {
    const double yaw = s * kPi / 2.0;
    const Eigen::Vector2d corner = s == 0 ? Eigen::Vector2d(0, 0)
                                 : s == 1 ? Eigen::Vector2d(side, 0)
                                 : s == 2 ? Eigen::Vector2d(side, side)
                                          : Eigen::Vector2d(0, side);
    const Eigen::Vector2d dir(std::cos(yaw), std::sin(yaw));
    for (int k = 0; k < per_side; ++k) {
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.linear() = rotation_from_ypr(yaw, pitch, roll);
      const Eigen::Vector2d xy = corner + dir * (side * k / per_side);
      T.translation() = Eigen::Vector3d(xy.x(), xy.y(), 0.1 * std::sin(0.3 * static_cast<double>(poses.size())));
      poses.push_back(T);
    }
  }
  return poses;
}

// Chains the true relative motions with a heading bias per step and a scale error: odometry
// drift in the directions a 4-DoF graph can correct.
std::vector<Eigen::Isometry3d> drifted(const std::vector<Eigen::Isometry3d>& truth, double yaw_bias_rad, double scale) {
  std::vector<Eigen::Isometry3d> out{truth[0]};
  Eigen::Vector3d p = truth[0].translation();
  double yaw = yaw_pitch_roll(truth[0].linear()).x();
  for (std::size_t k = 1; k < truth.size(); ++k) {
    const Eigen::Vector3d a = yaw_pitch_roll(truth[k - 1].linear());
    const Eigen::Vector3d b = yaw_pitch_roll(truth[k].linear());
    // The step in the heading frame of k-1, rotated by the drifted heading.
    const Eigen::Vector3d step =
        Eigen::AngleAxisd(-a.x(), Eigen::Vector3d::UnitZ()) * (truth[k].translation() - truth[k - 1].translation());
    yaw += yaw_bias_rad;
    p += Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * (scale * step);
    yaw += b.x() - a.x();
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = rotation_from_ypr(yaw, b.y(), b.z());
    T.translation() = p;
    out.push_back(T);
  }
  return out;
}

double max_position_error(const std::vector<Eigen::Isometry3d>& a, const std::vector<Eigen::Isometry3d>& b) {
  double e = 0.0;
  for (std::size_t k = 0; k < a.size(); ++k) e = std::max(e, (a[k].translation() - b[k].translation()).norm());
  return e;
}

double rmse(const std::vector<Eigen::Isometry3d>& a, const std::vector<Eigen::Isometry3d>& b) {
  double s = 0.0;
  for (std::size_t k = 0; k < a.size(); ++k) s += (a[k].translation() - b[k].translation()).squaredNorm();
  return std::sqrt(s / static_cast<double>(a.size()));
}

TEST(PoseGraph, YawPitchRollRoundTrip) {
  const Eigen::Matrix3d R = rotation_from_ypr(2.5, -0.3, 0.2);
  const Eigen::Vector3d ypr = yaw_pitch_roll(R);
  EXPECT_NEAR(ypr.x(), 2.5, 1e-12);
  EXPECT_NEAR(ypr.y(), -0.3, 1e-12);
  EXPECT_NEAR(ypr.z(), 0.2, 1e-12);
}

TEST(PoseGraph, LoopEdgesRemoveTheDriftOfASquare) {
  const auto truth = square_truth(10);
  const auto odom = drifted(truth, 0.004, 1.01);
  const double before = max_position_error(odom, truth);
  ASSERT_GT(before, 0.3);  // the drift is worth correcting

  std::vector<PoseGraphEdge> edges = sequential_edges(odom, 1);
  const std::size_t last = truth.size() - 1;
  // Loops found when the robot is back at the start: the last keyframes against the first ones,
  // measured exactly (as a verified PnP would, up to its noise).
  for (std::size_t i : {last, last - 1}) {
    for (std::size_t j : {std::size_t{0}, std::size_t{1}}) {
      edges.push_back({j, i, truth[j].inverse() * truth[i], EdgeKind::kLoop});
    }
  }
  const PoseGraphResult r = optimize_pose_graph(odom, edges);
  ASSERT_EQ(r.T_world_body.size(), truth.size());
  EXPECT_LT(r.final_cost, r.initial_cost);
  // Least squares spreads the loop's correction over all sequential edges, while the drift grows
  // along the path, so the corrected path is not the truth: measured 0.40 -> 0.10 m (max) and
  // 0.20 -> 0.05 m (RMSE).
  const double after = max_position_error(r.T_world_body, truth);
  EXPECT_LT(after, 0.3 * before) << "before " << before << " m, after " << after << " m";
  EXPECT_LT(rmse(r.T_world_body, truth), 0.3 * rmse(odom, truth))
      << "before " << rmse(odom, truth) << " m, after " << rmse(r.T_world_body, truth) << " m";
  // The loop closes: the last keyframe is where the truth puts it relative to the first.
  EXPECT_LT(((r.T_world_body[0].inverse() * r.T_world_body[last]).translation() -
             (truth[0].inverse() * truth[last]).translation())
                .norm(),
            0.05);
  // Node 0 is held and roll and pitch stay as they came.
  EXPECT_TRUE(r.T_world_body[0].isApprox(odom[0], 1e-12));
  for (std::size_t k = 0; k < truth.size(); ++k) {
    const Eigen::Vector3d in = yaw_pitch_roll(odom[k].linear());
    const Eigen::Vector3d out = yaw_pitch_roll(r.T_world_body[k].linear());
    EXPECT_NEAR(out.y(), in.y(), 1e-9);
    EXPECT_NEAR(out.z(), in.z(), 1e-9);
  }
}

// A 110 m run (a 28 m square, 400 keyframes, each linked to the 4 before it, as the loop closer
// links them) closed by one loop at its end: the graph must give way along the chain so that
// the loop's measurement holds. With sigmas per edge whatever the edge spans, counted ten times
// over by the overlapping edges, the chain was as stiff as 3.4 cm against a 2 cm loop edge and
// about a third of a 12 cm discrepancy stayed (OMFF on od_cuboid). Here: 8 cm, 3% left (23%
// with the old sigmas).
TEST(PoseGraph, OneLoopAtTheEndOfALongRunClosesIt) {
  const auto square = square_truth(100);
  std::vector<Eigen::Isometry3d> truth;
  for (const auto& T : square) {
    Eigen::Isometry3d S = T;
    S.translation().head<2>() *= 7.0;  // 4 m -> 28 m a side
    truth.push_back(S);
  }
  // A height drift (what a small pitch error makes of forward motion), which no heading change
  // can take up: 8 cm over the run.
  auto odom = truth;
  for (std::size_t k = 0; k < odom.size(); ++k) odom[k].translation().z() += 0.0002 * static_cast<double>(k);
  const std::size_t last = truth.size() - 1;
  const Eigen::Vector3d measured = (truth[0].inverse() * truth[last]).translation();
  const double before = ((odom[0].inverse() * odom[last]).translation() - measured).norm();
  ASSERT_GT(before, 0.05);
  std::vector<PoseGraphEdge> edges = sequential_edges(odom, 4);
  edges.push_back({0, last, truth[0].inverse() * truth[last], EdgeKind::kLoop});
  const PoseGraphResult r = optimize_pose_graph(odom, edges);
  const double after = ((r.T_world_body[0].inverse() * r.T_world_body[last]).translation() - measured).norm();
  EXPECT_LT(after, 0.1 * before) << "discrepancy at the loop " << before << " m before, " << after << " m after";
  EXPECT_LT(rmse(r.T_world_body, truth), 0.5 * rmse(odom, truth))
      << "before " << rmse(odom, truth) << " m, after " << rmse(r.T_world_body, truth) << " m";
}

TEST(PoseGraph, RejectsANegativeWalk) {
  const auto poses = square_truth(2);
  PoseGraphOptions o;
  o.sequential_position_walk_m = -0.01;
  EXPECT_THROW(optimize_pose_graph(poses, sequential_edges(poses), {}, o), std::invalid_argument);
  o = PoseGraphOptions{};
  o.sequential_yaw_walk_rad = -0.001;
  EXPECT_THROW(optimize_pose_graph(poses, sequential_edges(poses), {}, o), std::invalid_argument);
}

TEST(PoseGraph, WithoutLoopsNothingMoves) {
  const auto odom = drifted(square_truth(6), 0.01, 1.02);
  const PoseGraphResult r = optimize_pose_graph(odom, sequential_edges(odom, 4));
  for (std::size_t k = 0; k < odom.size(); ++k) {
    EXPECT_LT((r.T_world_body[k].translation() - odom[k].translation()).norm(), 1e-6) << k;
    EXPECT_TRUE(r.T_world_body[k].linear().isApprox(odom[k].linear(), 1e-6)) << k;
  }
}

TEST(PoseGraph, HeldNodesStayAndUnlinkedNodesKeepTheirPose) {
  const auto truth = square_truth(5);
  auto odom = drifted(truth, 0.01, 1.0);
  odom.push_back(truth[3]);  // a node with no edge
  std::vector<PoseGraphEdge> edges = sequential_edges(std::vector<Eigen::Isometry3d>(odom.begin(), odom.end() - 1), 1);
  edges.push_back({0, 19, truth[0].inverse() * truth[19], EdgeKind::kLoop});
  const PoseGraphResult r = optimize_pose_graph(odom, edges, {19});
  EXPECT_TRUE(r.T_world_body[19].isApprox(odom[19], 1e-12));
  EXPECT_TRUE(r.T_world_body[20].isApprox(odom[20], 1e-12));
  EXPECT_FALSE(r.T_world_body[0].isApprox(odom[0], 1e-6));  // node 0 is free now
}

TEST(PoseGraph, RejectsBadInput) {
  const auto poses = square_truth(2);
  EXPECT_THROW(optimize_pose_graph(poses, {{0, 8, Eigen::Isometry3d::Identity(), EdgeKind::kLoop}}),
               std::invalid_argument);
  EXPECT_THROW(optimize_pose_graph(poses, {{3, 3, Eigen::Isometry3d::Identity(), EdgeKind::kLoop}}),
               std::invalid_argument);
  EXPECT_THROW(optimize_pose_graph(poses, sequential_edges(poses), {8}), std::invalid_argument);
  PoseGraphOptions o;
  o.loop_position_sigma_m = 0.0;
  EXPECT_THROW(optimize_pose_graph(poses, sequential_edges(poses), {}, o), std::invalid_argument);
  EXPECT_THROW(sequential_edges(poses, 0), std::invalid_argument);
  // Nothing to do is not an error.
  EXPECT_TRUE(optimize_pose_graph({}, {}).T_world_body.empty());
}

}  // namespace
}  // namespace slam::loop
