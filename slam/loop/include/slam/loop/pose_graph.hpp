#pragma once
/// @file
/// The 4-DoF pose graph of loop closure (paper section 3.2, Eq. 11-15; VINS-Mono's 4-DoF
/// graph): with gravity known, roll and pitch of every keyframe are observable and stay as they
/// are; the graph moves the keyframe positions and headings only.
///
/// State (Eq. 11): per keyframe k its position p_k (m) and yaw psi_k (rad) in the world frame,
/// whose z axis is opposite to gravity. Observation between keyframes i and j (Eq. 12-13): the
/// position of j in i's frame, t_ij = R_i^T (p_j - p_i), and the heading change psi_ij =
/// psi_j - psi_i, with R_i = Rz(psi_i) Ry(theta_i) Rx(phi_i) and theta_i, phi_i held at the
/// input's pitch and roll. Residual (Eq. 14): [R_i^T (p_j - p_i) - t_ij; wrap(psi_j - psi_i -
/// psi_ij)] weighted by the edge's sigmas. Objective (Eq. 15): the sum over sequential edges
/// (S) plus the sum of a robust loss over loop edges (L), solved by Levenberg-Marquardt.
///
/// Frames: poses are T_world_body (any rigid frame works, as long as nodes and edges agree and
/// the world z axis is vertical). Ceres stays inside the library.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <vector>

namespace slam::loop {

enum class EdgeKind {
  kSequential,  ///< odometry between keyframes near in the trajectory (the set S)
  kLoop,        ///< a verified loop (the set L): robust loss
};

/// A relative pose measurement between two nodes.
struct PoseGraphEdge {
  std::size_t from = 0;  ///< node index i
  std::size_t to = 0;    ///< node index j
  /// The measured pose of j in i's frame, T_i^-1 T_j; only its translation and the heading change
  /// it implies with i's roll and pitch are used.
  Eigen::Isometry3d T_from_to = Eigen::Isometry3d::Identity();
  EdgeKind kind = EdgeKind::kSequential;
};

struct PoseGraphOptions {
  /// Sequential edges (odometry) follow a drift model: an edge spanning `steps` keyframe steps
  /// and |t_ij| metres has the variance steps * sigma^2 + |t_ij| * walk^2 (position; the same
  /// form for yaw), so the graph gives way where the robot travelled, not per keyframe. Each
  /// stretch of the trajectory is measured by several sequential edges (each keyframe linked to
  /// the 4 before it covers every step 10 times): an edge's variance is multiplied by the number
  /// of sequential edges covering its steps, so that the chain carries the odometry's
  /// information once. Before this model every edge had 0.01 m / 0.002 rad whatever it spanned:
  /// the chain was ~30 times stiffer than one edge and a loop at the end of a 110 m run kept
  /// about a third of its correction out (bench/RESULTS.md). (default: 0.002 m and 0.01 m per
  /// sqrt(m); 0.0005 rad and 0.002 rad per sqrt(m))
  double sequential_position_sigma_m = 0.002;
  double sequential_position_walk_m = 0.01;
  double sequential_yaw_sigma_rad = 0.0005;
  double sequential_yaw_walk_rad = 0.002;
  /// Sigmas of loop edges (m, rad). (default: 0.02, 0.005)
  double loop_position_sigma_m = 0.02;
  double loop_yaw_sigma_rad = 0.005;
  /// Huber threshold on the whitened loop residual (sigmas); beyond it a loop pulls linearly,
  /// so one wrong loop cannot drag the whole graph quadratically. Too low a threshold also caps
  /// the pull of right loops against the chain of sequential edges: at 1 sigma a 4 m drift over
  /// 500 keyframes was corrected to 3.4 m, at 10 to 0.29 m with the first sequential sigmas and
  /// 0.15 m with the drift model (bench/RESULTS.md). (default: 10)
  double loop_huber_sigmas = 10.0;
  int max_iterations = 100;  ///< Levenberg-Marquardt iterations (default: 100)
};

struct PoseGraphResult {
  std::vector<Eigen::Isometry3d> T_world_body;  ///< corrected poses, one per node
  double initial_cost = 0.0;
  double final_cost = 0.0;
  int iterations = 0;
  bool converged = false;  ///< the solver met a convergence criterion
};

/// Optimizes positions and yaws of `poses` (input T_world_body per node) under `edges`. Nodes in
/// `fixed` stay where they are (none given: node 0 is held). Nodes connected to no edge keep
/// their pose. Throws std::invalid_argument for an edge naming a node out of range or from == to,
/// a fixed index out of range, non-positive sigmas or negative walks.
PoseGraphResult optimize_pose_graph(const std::vector<Eigen::Isometry3d>& poses, const std::vector<PoseGraphEdge>& edges,
                                    const std::vector<std::size_t>& fixed = {}, const PoseGraphOptions& options = {});

/// Sequential edges from the poses themselves, each node to its `neighbours` successors (VINS-Mono
/// links each keyframe to the 4 before it). Throws std::invalid_argument for neighbours < 1.
std::vector<PoseGraphEdge> sequential_edges(const std::vector<Eigen::Isometry3d>& poses, int neighbours = 4);

/// Yaw, pitch, roll (rad) of a rotation R = Rz(yaw) Ry(pitch) Rx(roll).
Eigen::Vector3d yaw_pitch_roll(const Eigen::Matrix3d& R);
/// R = Rz(yaw) Ry(pitch) Rx(roll).
Eigen::Matrix3d rotation_from_ypr(double yaw, double pitch, double roll);

}  // namespace slam::loop
