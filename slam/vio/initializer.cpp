#include "initializer.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <cmath>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "estimator.hpp"

namespace slam::vio::internal {

using geometry::SO3;

namespace {

// Sampson distance of x_b^T [t]x R x_a = 0 (normalized coordinates).
double sampson(const Eigen::Matrix3d& E, const Eigen::Vector3d& xa, const Eigen::Vector3d& xb) {
  const Eigen::Vector3d Ea = E * xa, Etb = E.transpose() * xb;
  const double d = Ea.head<2>().squaredNorm() + Etb.head<2>().squaredNorm();
  return d > 0.0 ? xb.dot(Ea) / std::sqrt(d) : 0.0;
}

Eigen::Matrix3d essential(const SO3& R, const Eigen::Vector3d& t) {
  return geometry::hat(t) * R.matrix();
}

}  // namespace

bool refine_relative_pose(const std::vector<Eigen::Vector3d>& xa,
                          const std::vector<Eigen::Vector3d>& xb, double huber, SO3* R_b_a,
                          Eigen::Vector3d* t_b) {
  const int n = static_cast<int>(xa.size());
  if (n < 8) return false;
  SO3 R = *R_b_a;
  // t from the rotation: t . (R x_a x x_b) = 0 for every track; the least singular vector.
  Eigen::MatrixXd A(n, 3);
  for (int i = 0; i < n; ++i) A.row(i) = (R * xa[i]).cross(xb[i]).transpose();
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  Eigen::Vector3d t = svd.matrixV().col(2);
  if (t.dot(*t_b) < 0.0) t = -t;
  // Levenberg-Marquardt on (dtheta, two directions normal to t), Huber weights, numeric
  // Jacobian (5 parameters, a few hundred residuals).
  double lambda = 1e-3;
  const auto cost = [&](const SO3& Rx, const Eigen::Vector3d& tx) {
    double c = 0.0;
    const Eigen::Matrix3d E = essential(Rx, tx);
    for (int i = 0; i < n; ++i) {
      const double r = std::abs(sampson(E, xa[i], xb[i]));
      c += r <= huber ? r * r : 2.0 * huber * r - huber * huber;
    }
    return c;
  };
  const auto retract = [](const SO3& R0, const Eigen::Vector3d& t0,
                          const Eigen::Matrix<double, 5, 1>& d, SO3* R1, Eigen::Vector3d* t1) {
    Eigen::Vector3d b1 = t0.unitOrthogonal(), b2 = t0.cross(b1);
    *R1 = R0 * SO3::exp(d.head<3>());
    *t1 = (t0 + d[3] * b1 + d[4] * b2).normalized();
  };
  double c0 = cost(R, t);
  for (int it = 0; it < 20; ++it) {
    Eigen::MatrixXd J(n, 5);
    Eigen::VectorXd r(n), w(n);
    const Eigen::Matrix3d E = essential(R, t);
    for (int i = 0; i < n; ++i) {
      r[i] = sampson(E, xa[i], xb[i]);
      w[i] = std::abs(r[i]) <= huber ? 1.0 : huber / std::abs(r[i]);
    }
    for (int k = 0; k < 5; ++k) {
      Eigen::Matrix<double, 5, 1> d = Eigen::Matrix<double, 5, 1>::Zero();
      d[k] = 1e-6;
      SO3 Rp, Rm;
      Eigen::Vector3d tp, tm;
      retract(R, t, d, &Rp, &tp);
      retract(R, t, -d, &Rm, &tm);
      const Eigen::Matrix3d Ep = essential(Rp, tp), Em = essential(Rm, tm);
      for (int i = 0; i < n; ++i)
        J(i, k) = (sampson(Ep, xa[i], xb[i]) - sampson(Em, xa[i], xb[i])) / 2e-6;
    }
    const Eigen::Matrix<double, 5, 5> H = J.transpose() * w.asDiagonal() * J;
    const Eigen::Matrix<double, 5, 1> g = J.transpose() * w.asDiagonal() * r;
    bool improved = false;
    for (int tries = 0; tries < 8 && !improved; ++tries) {
      Eigen::Matrix<double, 5, 5> Hd = H;
      Hd.diagonal() *= 1.0 + lambda;
      const Eigen::Matrix<double, 5, 1> d = -Hd.ldlt().solve(g);
      if (!d.allFinite()) return false;
      SO3 R1;
      Eigen::Vector3d t1;
      retract(R, t, d, &R1, &t1);
      const double c1 = cost(R1, t1);
      if (c1 < c0) {
        const bool converged = d.norm() < 1e-10 || c0 - c1 < 1e-12 * c0;
        R = R1;
        t = t1;
        c0 = c1;
        lambda = std::max(1e-7, lambda * 0.1);
        improved = true;
        if (converged) it = 20;
      } else {
        lambda *= 10.0;
      }
    }
    if (!improved) break;
  }
  *R_b_a = R;
  *t_b = t;
  return true;
}

VisualRotation relative_rotation(const std::vector<FeatureObservation>& a,
                                 const std::vector<FeatureObservation>& b, const SO3& R_ca_cb_prior,
                                 const VisualRotationOptions& o) {
  VisualRotation out;
  std::map<std::uint64_t, Eigen::Vector2d> in_a;
  for (const auto& f : a) in_a[f.id] = f.xy;
  std::vector<cv::Point2d> pa, pb;
  const SO3 R_cb_ca = R_ca_cb_prior.inverse();
  double parallax = 0.0;
  for (const auto& f : b) {
    const auto it = in_a.find(f.id);
    if (it == in_a.end()) continue;
    pa.emplace_back(it->second.x(), it->second.y());
    pb.emplace_back(f.xy.x(), f.xy.y());
    // Where the track would be after the rotation alone; what is left is the translation's.
    const Eigen::Vector3d r = R_cb_ca * Eigen::Vector3d(it->second.x(), it->second.y(), 1.0);
    if (r.z() > 1e-6) parallax += (r.head<2>() / r.z() - f.xy).norm() * o.focal_px;
  }
  out.common = static_cast<int>(pa.size());
  if (out.common < o.min_inliers) {
    out.why = "few common tracks";
    return out;
  }
  out.parallax_px = parallax / out.common;
  if (out.parallax_px < o.min_parallax_px) {
    out.why = "little parallax";
    return out;
  }
  cv::Mat mask;
  // USAC with local optimization and a final least-squares polish of E on the inliers: the
  // rotation of a minimal 5-point sample alone is too noisy for the gyro bias.
  const cv::Mat E = cv::findEssentialMat(pa, pb, cv::Mat::eye(3, 3, CV_64F), cv::USAC_ACCURATE,
                                         0.999, o.ransac_threshold_px / o.focal_px, 1000, mask);
  if (E.rows < 3 || E.cols != 3) {
    out.why = "no essential matrix";
    return out;
  }
  cv::Mat R, t;
  const int inliers =
      cv::recoverPose(E.rowRange(0, 3), pa, pb, cv::Mat::eye(3, 3, CV_64F), R, t, mask);
  out.inliers = inliers;
  if (inliers < o.min_inliers) {
    out.why = "few inliers";
    return out;
  }
  Eigen::Vector3d t_cb;
  for (int r = 0; r < 3; ++r) t_cb[r] = t.at<double>(r, 0);
  // The essential matrix's own rotation is not good enough: on the simulator's rooms (walls and
  // floor, forward motion, ~10 px of parallax) it was off by 0.01-0.05 rad in one pair of three.
  // It serves for the inliers and the direction of t; the rotation and translation are then
  // refined on the inliers from the gyro's rotation (minimizing the Sampson error).
  std::vector<Eigen::Vector3d> xa, xb;
  for (int i = 0; i < mask.rows; ++i) {
    if (mask.at<unsigned char>(i) == 0) continue;
    xa.emplace_back(pa[i].x, pa[i].y, 1.0);
    xb.emplace_back(pb[i].x, pb[i].y, 1.0);
  }
  SO3 R_cb_ca_ref = R_cb_ca;
  Eigen::Vector3d t_ref = t_cb.normalized();
  if (!refine_relative_pose(xa, xb, o.ransac_threshold_px / o.focal_px, &R_cb_ca_ref, &t_ref)) {
    out.why = "refinement failed";
    return out;
  }
  if (t_ref.dot(t_cb) < 0.0) t_ref = -t_ref;  // the essential matrix's cheirality decides the sign
  // x_b = R x_a + t, so camera b's orientation in a is R^T, its centre -R^T t.
  out.R_ca_cb = R_cb_ca_ref.inverse();
  out.t_dir_ca = (-(R_cb_ca_ref.inverse() * t_ref)).normalized();
  out.ok = true;
  return out;
}

GyroBiasResult solve_gyro_bias(const std::vector<RotationPair>& pairs, const Eigen::Vector3d& bg0,
                               const GyroBiasOptions& o) {
  GyroBiasResult out;
  out.gyro_bias_radps = bg0;
  if (pairs.empty()) {
    out.why = "no rotation pairs";
    return out;
  }
  Eigen::Vector3d bg = bg0;
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (int it = 0; it < o.iterations; ++it) {
    // r_k(bg + d) = Log(Exp(J_k d)^T dR_k(bg)^T R_vis) ~= e_k - Jl^-1(e_k) J_k d, where
    // dR_k(bg + d) = dR_k(bg) Exp(J_k d) to first order (J_k = dR/dbg at the preintegration's
    // linearization point, as the IMU factor uses it).
    H.setZero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (const auto& p : pairs) {
      const Eigen::Vector3d e =
          (p.pre->corrected_delta_R(bg).inverse() * p.R_imui_imuj_visual).log();
      const Eigen::Matrix3d A = SO3::left_jacobian_inverse(e) * p.pre->dR_dbg();
      H += A.transpose() * A;
      g += A.transpose() * e;
    }
    const Eigen::Vector3d d = H.ldlt().solve(g);
    if (!d.allFinite()) break;
    bg += d;
    if (d.norm() < 1e-9) break;
  }
  double sq = 0.0;
  H.setZero();
  for (const auto& p : pairs) {
    const Eigen::Vector3d e = (p.pre->corrected_delta_R(bg).inverse() * p.R_imui_imuj_visual).log();
    sq += e.squaredNorm();
    const Eigen::Matrix3d A = SO3::left_jacobian_inverse(e) * p.pre->dR_dbg();
    H += A.transpose() * A;
  }
  out.rms_residual_rad = std::sqrt(sq / (3.0 * static_cast<double>(pairs.size())));
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(H);
  out.min_information_s2 = eig.eigenvalues()[0];
  const double sigma_rot = std::max(out.rms_residual_rad, o.min_rotation_sigma_rad);
  out.sigma_radps = out.min_information_s2 > 0.0 ? sigma_rot / std::sqrt(out.min_information_s2)
                                                 : std::numeric_limits<double>::infinity();
  out.gyro_bias_radps = bg;
  if (!bg.allFinite()) {
    out.gyro_bias_radps = bg0;
    out.why = "not finite";
  } else if (out.rms_residual_rad > o.max_rms_residual_rad) {
    out.why = "rotations inconsistent";
  } else if (!(out.sigma_radps <= o.max_sigma_radps)) {
    out.why = "bias not determined";
  } else {
    out.ok = true;
  }
  return out;
}

namespace {

// Weighted linear least squares in normal-equation form.
struct Normal {
  Eigen::MatrixXd H;
  Eigen::VectorXd b;
  explicit Normal(int n) : H(Eigen::MatrixXd::Zero(n, n)), b(Eigen::VectorXd::Zero(n)) {}
  // Rows A x = y with information W.
  void add(const Eigen::MatrixXd& A, const Eigen::Vector3d& y, const Eigen::Matrix3d& W) {
    H += A.transpose() * W * A;
    b += A.transpose() * W * y;
  }
};

}  // namespace

AlignmentResult align_velocity_gravity(const std::vector<AlignmentFrame>& frames,
                                       const Eigen::Vector3d& bg, const AlignmentOptions& o) {
  AlignmentResult out;
  const int n = static_cast<int>(frames.size());
  if (n < 2) {
    out.why = "too few frames";
    return out;
  }
  out.R_imu0_imuk.assign(static_cast<std::size_t>(n), SO3());
  for (int k = 1; k < n; ++k) {
    out.R_imu0_imuk[k] = out.R_imu0_imuk[k - 1] * frames[k].pre->corrected_delta_R(bg);
  }
  // x = [v_0 .. v_{n-1}, g, s] (s only in the free fit).
  const auto solve = [&](bool free_scale, double* scale, double* scale_sigma) -> Eigen::VectorXd {
    const int nx = 3 * n + 3 + (free_scale ? 1 : 0);
    const int ig = 3 * n;
    Normal ne(nx);
    for (int k = 0; k < n; ++k) {
      // v_k - s v_enc = 0 (or v_k = v_enc with s = 1).
      Eigen::MatrixXd A = Eigen::MatrixXd::Zero(3, nx);
      A.block<3, 3>(0, 3 * k).setIdentity();
      Eigen::Vector3d y = Eigen::Vector3d::Zero();
      if (free_scale)
        A.block<3, 1>(0, nx - 1) = -frames[k].v_encoder_imu_mps;
      else
        y = frames[k].v_encoder_imu_mps;
      const Eigen::Matrix3d W =
          frames[k].weight *
          o.encoder_sigma_mps.cwiseAbs2().cwiseInverse().asDiagonal().toDenseMatrix();
      ne.add(A, y, W);
    }
    for (int k = 1; k < n; ++k) {
      const ImuPreintegration& pre = *frames[k].pre;
      const double dt = pre.dt_s();
      const Eigen::Matrix3d Ri = out.R_imu0_imuk[k - 1].matrix(), Rj = out.R_imu0_imuk[k].matrix();
      // R_i^T (R_j v_j - R_i v_i - g dt) = dv(bg)
      Eigen::MatrixXd A = Eigen::MatrixXd::Zero(3, nx);
      A.block<3, 3>(0, 3 * k) = Ri.transpose() * Rj;
      A.block<3, 3>(0, 3 * (k - 1)) = -Eigen::Matrix3d::Identity();
      A.block<3, 3>(0, ig) = -Ri.transpose() * dt;
      const Eigen::Vector3d y = pre.corrected_delta_v(bg, pre.accel_bias_mps2());
      const Eigen::Matrix3d cov =
          pre.covariance().block<3, 3>(3, 3) +
          Eigen::Matrix3d::Identity() * std::pow(o.accel_bias_sigma_mps2 * dt, 2);
      ne.add(A, y, cov.inverse());
    }
    if (free_scale) {
      // A weak prior s = 1 +- 1 keeps the problem regular when s is not observable (no change
      // of velocity: v_k and s trade off exactly); then sigma_s ~ 1 and the check is skipped.
      ne.H(nx - 1, nx - 1) += 1.0;
      ne.b[nx - 1] += 1.0;
    }
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(ne.H);
    const Eigen::VectorXd x = ldlt.solve(ne.b);
    if (free_scale && scale && scale_sigma) {
      // Reported as the encoder's reading over the truth, v_enc = (1 / s) v.
      Eigen::VectorXd e = Eigen::VectorXd::Zero(nx);
      e[nx - 1] = 1.0;
      const double s = x[nx - 1];
      *scale = 1.0 / s;
      *scale_sigma = std::sqrt(std::max(0.0, ldlt.solve(e)[nx - 1])) / (s * s);
    }
    return x;
  };
  const Eigen::VectorXd free = solve(true, &out.encoder_scale, &out.encoder_scale_sigma);
  const Eigen::VectorXd x = solve(false, nullptr, nullptr);
  if (!free.allFinite() || !x.allFinite()) {
    out.why = "not finite";
    return out;
  }
  out.gravity_norm_mps2 = x.segment<3>(3 * n).norm();
  out.scale_checked = out.encoder_scale_sigma <= o.scale_check_sigma;
  if (std::abs(out.gravity_norm_mps2 - o.gravity_mps2) > o.gravity_tolerance_mps2) {
    out.why = "gravity magnitude off";
    return out;
  }
  if (out.scale_checked && std::abs(out.encoder_scale - 1.0) > o.max_scale_error) {
    out.why = "encoder scale disagrees with the IMU";
    return out;
  }
  out.g_imu0 = x.segment<3>(3 * n).normalized() * o.gravity_mps2;
  out.v_imu_mps.resize(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) out.v_imu_mps[k] = x.segment<3>(3 * k);
  out.ok = true;
  return out;
}

}  // namespace slam::vio::internal
