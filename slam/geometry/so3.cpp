#include "slam/geometry/so3.hpp"

#include <cmath>

namespace slam::geometry {
namespace {
constexpr double kSmallAngle = 1e-6;  // below this, closed forms lose digits: use series
}

Eigen::Matrix3d hat(const Eigen::Vector3d& w) {
  Eigen::Matrix3d W;
  W << 0.0, -w.z(), w.y(),  //
      w.z(), 0.0, -w.x(),   //
      -w.y(), w.x(), 0.0;
  return W;
}

Eigen::Vector3d vee(const Eigen::Matrix3d& W) {
  return 0.5 * Eigen::Vector3d(W(2, 1) - W(1, 2), W(0, 2) - W(2, 0), W(1, 0) - W(0, 1));
}

SO3::SO3(const Eigen::Quaterniond& q) : q_(q.normalized()) {}

SO3 SO3::from_matrix(const Eigen::Matrix3d& R) {
  // Nearest rotation in the Frobenius sense (polar decomposition through the SVD).
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0.0) S(2, 2) = -1.0;
  return SO3(Eigen::Quaterniond(svd.matrixU() * S * svd.matrixV().transpose()));
}

SO3 SO3::exp(const Eigen::Vector3d& phi) {
  const double theta2 = phi.squaredNorm();
  const double theta = std::sqrt(theta2);
  double real;
  double imag_factor;  // sin(theta/2) / theta
  if (theta < kSmallAngle) {
    real = 1.0 - theta2 / 8.0;
    imag_factor = 0.5 - theta2 / 48.0;
  } else {
    real = std::cos(0.5 * theta);
    imag_factor = std::sin(0.5 * theta) / theta;
  }
  const Eigen::Quaterniond q(real, imag_factor * phi.x(), imag_factor * phi.y(),
                             imag_factor * phi.z());
  return SO3(q.normalized(), kNormalized);
}

Eigen::Vector3d SO3::log() const {
  // Shortest rotation: w >= 0. atan2 keeps the angle accurate near 0 and near pi.
  Eigen::Quaterniond q = q_;
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const Eigen::Vector3d v = q.vec();
  const double n = v.norm();
  if (n < kSmallAngle) {
    // theta = 2 atan(n / w) ~= 2 n / w (1 - n^2 / (3 w^2))
    const double w = q.w();
    return (2.0 / w - 2.0 * n * n / (3.0 * w * w * w)) * v;
  }
  const double theta = 2.0 * std::atan2(n, q.w());
  return (theta / n) * v;
}

Eigen::Matrix3d SO3::right_jacobian(const Eigen::Vector3d& phi) {
  return left_jacobian(-phi);
}

Eigen::Matrix3d SO3::right_jacobian_inverse(const Eigen::Vector3d& phi) {
  return left_jacobian_inverse(-phi);
}

Eigen::Matrix3d SO3::left_jacobian(const Eigen::Vector3d& phi) {
  const double theta2 = phi.squaredNorm();
  const double theta = std::sqrt(theta2);
  const Eigen::Matrix3d W = hat(phi);
  if (theta < kSmallAngle) {
    return Eigen::Matrix3d::Identity() + 0.5 * W + W * W / 6.0;
  }
  const double a = (1.0 - std::cos(theta)) / theta2;
  const double b = (theta - std::sin(theta)) / (theta2 * theta);
  return Eigen::Matrix3d::Identity() + a * W + b * W * W;
}

Eigen::Matrix3d SO3::left_jacobian_inverse(const Eigen::Vector3d& phi) {
  const double theta2 = phi.squaredNorm();
  const double theta = std::sqrt(theta2);
  const Eigen::Matrix3d W = hat(phi);
  if (theta < kSmallAngle) {
    return Eigen::Matrix3d::Identity() - 0.5 * W + W * W / 12.0;
  }
  // (1 - (theta/2) cot(theta/2)) / theta^2: stable up to and including theta = pi.
  const double half = 0.5 * theta;
  const double c = (1.0 - half * std::cos(half) / std::sin(half)) / theta2;
  return Eigen::Matrix3d::Identity() - 0.5 * W + c * W * W;
}

}  // namespace slam::geometry
