// The 4-DoF pose graph (pose_graph.hpp): Ceres with automatic derivatives of the Eq. 14 residual.

#include "slam/loop/pose_graph.hpp"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace slam::loop {

namespace {

// Eq. 14 for one edge: the position of j in i's frame and the heading change, whitened.
struct FourDofResidual {
  Eigen::Vector3d t_ij;       // measured position of j in i's frame (m)
  double yaw_ij = 0.0;        // measured heading change (rad)
  Eigen::Matrix3d Rrp_i_T;    // (Ry(pitch_i) Rx(roll_i))^T, held fixed
  double inv_sigma_p = 1.0;   // 1/m
  double inv_sigma_yaw = 1.0; // 1/rad

  template <typename T>
  bool operator()(const T* yaw_i, const T* p_i, const T* yaw_j, const T* p_j, T* r) const {
    using std::atan2;
    using std::cos;
    using std::sin;
    const T d0 = p_j[0] - p_i[0];
    const T d1 = p_j[1] - p_i[1];
    const T d2 = p_j[2] - p_i[2];
    // Rz(yaw_i)^T d, then the fixed tilt.
    const T c = cos(yaw_i[0]);
    const T s = sin(yaw_i[0]);
    const T z0 = c * d0 + s * d1;
    const T z1 = -s * d0 + c * d1;
    for (int k = 0; k < 3; ++k) {
      const T local = Rrp_i_T(k, 0) * z0 + Rrp_i_T(k, 1) * z1 + Rrp_i_T(k, 2) * d2;
      r[k] = (local - t_ij[k]) * inv_sigma_p;
    }
    const T e = yaw_j[0] - yaw_i[0] - yaw_ij;
    r[3] = atan2(sin(e), cos(e)) * inv_sigma_yaw;
    return true;
  }
};

double wrap_angle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

}  // namespace

Eigen::Vector3d yaw_pitch_roll(const Eigen::Matrix3d& R) {
  const double yaw = std::atan2(R(1, 0), R(0, 0));
  const double pitch = std::atan2(-R(2, 0), std::hypot(R(0, 0), R(1, 0)));
  const double roll = std::atan2(R(2, 1), R(2, 2));
  return {yaw, pitch, roll};
}

Eigen::Matrix3d rotation_from_ypr(double yaw, double pitch, double roll) {
  return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

std::vector<PoseGraphEdge> sequential_edges(const std::vector<Eigen::Isometry3d>& poses, int neighbours) {
  if (neighbours < 1) throw std::invalid_argument("sequential_edges: neighbours must be >= 1");
  std::vector<PoseGraphEdge> edges;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    for (std::size_t j = i + 1; j < poses.size() && j <= i + static_cast<std::size_t>(neighbours); ++j) {
      edges.push_back({i, j, poses[i].inverse() * poses[j], EdgeKind::kSequential});
    }
  }
  return edges;
}

PoseGraphResult optimize_pose_graph(const std::vector<Eigen::Isometry3d>& poses, const std::vector<PoseGraphEdge>& edges,
                                    const std::vector<std::size_t>& fixed, const PoseGraphOptions& options) {
  const std::size_t n = poses.size();
  for (const PoseGraphEdge& e : edges) {
    if (e.from >= n || e.to >= n || e.from == e.to) {
      throw std::invalid_argument("pose graph: edge " + std::to_string(e.from) + " -> " + std::to_string(e.to) +
                                  " is not between two of the " + std::to_string(n) + " nodes");
    }
  }
  for (std::size_t f : fixed) {
    if (f >= n) throw std::invalid_argument("pose graph: fixed node " + std::to_string(f) + " out of range");
  }
  if (!(options.sequential_position_sigma_m > 0 && options.sequential_yaw_sigma_rad > 0 &&
        options.loop_position_sigma_m > 0 && options.loop_yaw_sigma_rad > 0 && options.loop_huber_sigmas > 0)) {
    throw std::invalid_argument("pose graph: sigmas and the Huber threshold must be > 0");
  }
  if (!(options.sequential_position_walk_m >= 0 && options.sequential_yaw_walk_rad >= 0)) {
    throw std::invalid_argument("pose graph: the sequential walks must be >= 0");
  }

  PoseGraphResult result;
  result.T_world_body = poses;
  if (n == 0 || edges.empty()) {
    result.converged = true;
    return result;
  }

  std::vector<Eigen::Vector3d> ypr(n);
  std::vector<double> yaw(n);
  std::vector<Eigen::Vector3d> position(n);
  for (std::size_t k = 0; k < n; ++k) {
    ypr[k] = yaw_pitch_roll(poses[k].linear());
    yaw[k] = ypr[k].x();
    position[k] = poses[k].translation();
  }

  // How many sequential edges cover each keyframe step k -> k+1 (a difference array).
  std::vector<int> cover(n + 1, 0);
  for (const PoseGraphEdge& e : edges) {
    if (e.kind != EdgeKind::kSequential) continue;
    ++cover[std::min(e.from, e.to)];
    --cover[std::max(e.from, e.to)];
  }
  for (std::size_t k = 1; k < cover.size(); ++k) cover[k] += cover[k - 1];

  ceres::Problem problem;
  for (const PoseGraphEdge& e : edges) {
    const bool loop = e.kind == EdgeKind::kLoop;
    double sigma_p = options.loop_position_sigma_m, sigma_yaw = options.loop_yaw_sigma_rad;
    if (!loop) {
      const std::size_t a = std::min(e.from, e.to), b = std::max(e.from, e.to);
      int covering = 1;
      for (std::size_t k = a; k < b; ++k) covering = std::max(covering, cover[k]);
      const double steps = static_cast<double>(b - a), metres = e.T_from_to.translation().norm();
      const auto sigma = [&](double per_step, double walk) {
        return std::sqrt(covering * (steps * per_step * per_step + metres * walk * walk));
      };
      sigma_p = sigma(options.sequential_position_sigma_m, options.sequential_position_walk_m);
      sigma_yaw = sigma(options.sequential_yaw_sigma_rad, options.sequential_yaw_walk_rad);
    }
    auto* functor = new FourDofResidual;
    functor->t_ij = e.T_from_to.translation();
    const Eigen::Matrix3d R_i = poses[e.from].linear();
    functor->yaw_ij = wrap_angle(yaw_pitch_roll(R_i * e.T_from_to.linear()).x() - yaw[e.from]);
    functor->Rrp_i_T = rotation_from_ypr(0.0, ypr[e.from].y(), ypr[e.from].z()).transpose();
    functor->inv_sigma_p = 1.0 / sigma_p;
    functor->inv_sigma_yaw = 1.0 / sigma_yaw;
    auto* cost = new ceres::AutoDiffCostFunction<FourDofResidual, 4, 1, 3, 1, 3>(functor);
    ceres::LossFunction* loss = loop ? new ceres::HuberLoss(options.loop_huber_sigmas) : nullptr;
    problem.AddResidualBlock(cost, loss, &yaw[e.from], position[e.from].data(), &yaw[e.to], position[e.to].data());
  }
  std::vector<std::size_t> held = fixed;
  if (held.empty()) held.push_back(0);
  for (std::size_t f : held) {
    if (problem.HasParameterBlock(&yaw[f])) {
      problem.SetParameterBlockConstant(&yaw[f]);
      problem.SetParameterBlockConstant(position[f].data());
    }
  }

  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.minimizer_type = ceres::TRUST_REGION;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.max_num_iterations = options.max_iterations;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);

  result.initial_cost = summary.initial_cost;
  result.final_cost = summary.final_cost;
  result.iterations = static_cast<int>(summary.iterations.size());
  result.converged = summary.termination_type == ceres::CONVERGENCE;
  for (std::size_t k = 0; k < n; ++k) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    // R = Rz(yaw) Ry(pitch) Rx(roll), so turning the heading is a rotation about world z.
    T.linear() = Eigen::AngleAxisd(wrap_angle(yaw[k] - ypr[k].x()), Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                 poses[k].linear();
    T.translation() = position[k];
    result.T_world_body[k] = T;
  }
  return result;
}

}  // namespace slam::loop
