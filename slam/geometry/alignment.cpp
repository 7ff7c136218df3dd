#include "slam/geometry/alignment.hpp"

#include <Eigen/SVD>
#include <stdexcept>
#include <string>

namespace slam::geometry {

Sim3 align_points(const Eigen::Matrix3Xd& model, const Eigen::Matrix3Xd& data, AlignmentKind kind) {
  const Eigen::Index n = model.cols();
  if (n != data.cols()) {
    throw std::invalid_argument("align_points: " + std::to_string(n) + " model points but " +
                                std::to_string(data.cols()) + " data points");
  }
  if (n < 3) {
    throw std::invalid_argument("align_points: need at least 3 corresponding points, got " +
                                std::to_string(n));
  }
  const Eigen::Vector3d model_mean = model.rowwise().mean();
  const Eigen::Vector3d data_mean = data.rowwise().mean();
  const Eigen::Matrix3Xd m = model.colwise() - model_mean;
  const Eigen::Matrix3Xd d = data.colwise() - data_mean;
  const double model_var = m.squaredNorm() / static_cast<double>(n);
  if (model_var < 1e-24) throw std::invalid_argument("align_points: all model points coincide");

  // Cross-covariance; its SVD gives the rotation (Umeyama 1991, Eq. 38-43).
  const Eigen::Matrix3d sigma = d * m.transpose() / static_cast<double>(n);
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(sigma, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0.0) S(2, 2) = -1.0;
  const Eigen::Matrix3d R = svd.matrixU() * S * svd.matrixV().transpose();

  Sim3 out;
  out.rotation = SO3::from_matrix(R);
  out.scale = kind == AlignmentKind::kSim3
                  ? (svd.singularValues().asDiagonal() * S).trace() / model_var
                  : 1.0;
  out.translation = data_mean - out.scale * (R * model_mean);
  return out;
}

}  // namespace slam::geometry
