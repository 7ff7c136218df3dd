#include "slam/rgbd/pose_optimizer.hpp"

#include <ceres/ceres.h>

#include <cmath>
#include <memory>

#include "residuals.hpp"

namespace slam::rgbd {

namespace {

using internal::Pinhole;

struct Term {
  std::unique_ptr<ceres::CostFunction> cost;
  int dim = 2;
  double chi2 = 5.991;
  ceres::LossFunction* loss = nullptr;  // shared, not owned
  bool inlier = true;
  bool always = false;  // the prior: never classified
};

double whitened_chi2(const Term& term, const double* pose) {
  double r[6];
  const double* params[1] = {pose};
  term.cost->Evaluate(params, r, nullptr);
  double s = 0.0;
  for (int i = 0; i < term.dim; ++i) s += r[i] * r[i];
  return s;
}

}  // namespace

PoseResult optimize_pose(const PoseProblem& problem, const Eigen::Isometry3d& initial, const PoseOptimizerOptions& o) {
  const Pinhole K{problem.camera.fx, problem.camera.fy, problem.camera.cx, problem.camera.cy};
  ceres::HuberLoss huber_point(std::sqrt(o.chi2_point));
  ceres::HuberLoss huber_point_depth(std::sqrt(o.chi2_point_depth));
  ceres::HuberLoss huber_line(std::sqrt(o.chi2_line));
  ceres::HuberLoss huber_plane(std::sqrt(o.chi2_plane));
  ceres::HuberLoss huber_manhattan(std::sqrt(o.chi2_manhattan));

  std::vector<Term> terms;
  terms.reserve(problem.points.size() + problem.lines.size() + problem.planes.size() + 2);
  for (const auto& p : problem.points) {
    if (p.depth_m > 0.0 && p.depth_sigma_m > 0.0) {
      terms.push_back({std::make_unique<internal::RgbdPointPoseResidual>(K, p.uv_px, 1.0 / p.sigma_px, p.depth_m,
                                                                         1.0 / p.depth_sigma_m, p.p_world_m),
                       3, o.chi2_point_depth, &huber_point_depth});
    } else {
      terms.push_back({std::make_unique<internal::PointPoseResidual>(K, p.uv_px, 1.0 / p.sigma_px, p.p_world_m), 2,
                       o.chi2_point, &huber_point});
    }
  }
  for (const auto& l : problem.lines) {
    terms.push_back({std::make_unique<internal::LinePoseResidual>(K, l.coeffs, 1.0 / l.sigma_px, l.start_world_m,
                                                                  l.end_world_m),
                     2, o.chi2_line, &huber_line});
  }
  for (const auto& p : problem.planes) {
    terms.push_back({std::make_unique<internal::PlanePoseResidual>(p.normal_camera, p.offset_camera_m, p.information,
                                                                   p.normal_world, p.offset_world_m),
                     3, o.chi2_plane, &huber_plane});
  }
  if (problem.manhattan) {
    terms.push_back({std::make_unique<internal::ManhattanResidual>(problem.manhattan->R_camera_manhattan,
                                                                   problem.manhattan->R_world_manhattan,
                                                                   1.0 / problem.manhattan->sigma_rad),
                     3, o.chi2_manhattan, &huber_manhattan});
  }
  const std::size_t visual_terms = terms.size();
  if (problem.prior) {
    terms.push_back({std::make_unique<internal::PosePriorResidual>(problem.prior->T_camera_world,
                                                                   problem.prior->information),
                     6, 0.0, nullptr, true, true});
  }

  PoseResult result;
  result.T_camera_world = initial;
  double pose[7];
  internal::pose_to_block(initial, pose);
  internal::PoseManifold manifold;

  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = o.iterations_per_round;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;

  for (int round = 0; round < std::max(1, o.rounds); ++round) {
    const bool last = round == o.rounds - 1;
    ceres::Problem cp(po);
    cp.AddParameterBlock(pose, 7, &manifold);
    int active = 0;
    for (auto& term : terms) {
      if (!term.inlier) continue;
      ceres::LossFunction* loss = (last && o.plain_last_round) ? nullptr : term.loss;
      cp.AddResidualBlock(term.cost.get(), loss, pose);
      if (!term.always) ++active;
    }
    if (active == 0 && !problem.prior) break;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &cp, &summary);
    result.converged = summary.IsSolutionUsable();
    // Classify every visual term at the new pose (outliers may come back, as in ORB-SLAM2).
    int inliers = 0;
    for (std::size_t i = 0; i < visual_terms; ++i) {
      terms[i].inlier = whitened_chi2(terms[i], pose) <= terms[i].chi2;
      inliers += terms[i].inlier ? 1 : 0;
    }
    if (inliers < 10 && !last && visual_terms > 0 && problem.points.size() >= 10) {
      // ORB-SLAM2 stops refining once too few edges are left.
      if (inliers < 5) break;
    }
  }

  result.T_camera_world = internal::block_to_pose(pose);
  std::size_t k = 0;
  const auto take = [&](std::size_t n, std::vector<bool>* flags, int* count) {
    flags->resize(n);
    for (std::size_t i = 0; i < n; ++i, ++k) {
      (*flags)[i] = terms[k].inlier;
      *count += terms[k].inlier ? 1 : 0;
    }
  };
  take(problem.points.size(), &result.point_inlier, &result.point_inliers);
  take(problem.lines.size(), &result.line_inlier, &result.line_inliers);
  take(problem.planes.size(), &result.plane_inlier, &result.plane_inliers);
  if (problem.manhattan) result.manhattan_inlier = terms[k++].inlier;

  // Information of the inlier visual terms at the solution.
  const double* params[1] = {pose};
  for (std::size_t i = 0; i < visual_terms; ++i) {
    if (!terms[i].inlier) continue;
    const int dim = terms[i].dim;
    double r[6];
    double J[6 * 7];
    double* jac[1] = {J};
    terms[i].cost->Evaluate(params, r, jac);
    const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 7, Eigen::RowMajor>> Jm(J, dim, 7);
    result.visual_information += Jm.leftCols<6>().transpose() * Jm.leftCols<6>();
  }
  return result;
}

}  // namespace slam::rgbd
