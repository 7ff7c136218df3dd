#include "factors.hpp"

#include <ceres/rotation.h>

#include <Eigen/Eigenvalues>
#include <map>

#include "slam/geometry/so3.hpp"

namespace slam::vio::internal {
namespace {

using geometry::hat;
using geometry::SO3;

template <typename T>
Eigen::Quaternion<T> exp_quaternion(const Eigen::Matrix<T, 3, 1>& phi) {
  T wxyz[4];
  ceres::AngleAxisToQuaternion(phi.data(), wxyz);
  return Eigen::Quaternion<T>(wxyz[0], wxyz[1], wxyz[2], wxyz[3]);
}

template <typename T>
Eigen::Matrix<T, 3, 1> log_quaternion(const Eigen::Quaternion<T>& q) {
  const T wxyz[4] = {q.w(), q.x(), q.y(), q.z()};
  Eigen::Matrix<T, 3, 1> phi;
  ceres::QuaternionToAngleAxis(wxyz, phi.data());
  return phi;
}

Eigen::Matrix<double, 15, 15> sqrt_information(const Matrix15d& covariance) {
  // Tiny regularization: the bias blocks of a very short interval are nearly singular.
  Matrix15d cov = 0.5 * (covariance + covariance.transpose());
  cov += Matrix15d::Identity() * 1e-12;
  const Matrix15d info = cov.inverse();
  const Eigen::LLT<Matrix15d> llt(0.5 * (info + info.transpose()));
  return llt.matrixL().transpose();
}

struct ImuFunctor {
  const ImuPreintegration* pre;
  Eigen::Matrix<double, 15, 15> sqrt_info;

  template <typename T>
  bool operator()(const T* pose_i, const T* sb_i, const T* pose_j, const T* sb_j, T* out) const {
    using V3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const V3> p_i(pose_i), p_j(pose_j);
    const Eigen::Map<const Eigen::Quaternion<T>> q_i(pose_i + 3), q_j(pose_j + 3);
    const Eigen::Map<const V3> v_i(sb_i), bg_i(sb_i + 3), ba_i(sb_i + 6);
    const Eigen::Map<const V3> v_j(sb_j), bg_j(sb_j + 3), ba_j(sb_j + 6);
    const V3 dbg = bg_i - pre->gyro_bias_radps().cast<T>();
    const V3 dba = ba_i - pre->accel_bias_mps2().cast<T>();
    const Eigen::Quaternion<T> dR =
        pre->delta_R().quaternion().cast<T>() * exp_quaternion<T>(pre->dR_dbg().cast<T>() * dbg);
    const V3 dv = pre->delta_v().cast<T>() + pre->dv_dbg().cast<T>() * dbg + pre->dv_dba().cast<T>() * dba;
    const V3 dp = pre->delta_p().cast<T>() + pre->dp_dbg().cast<T>() * dbg + pre->dp_dba().cast<T>() * dba;
    const T dt = T(pre->dt_s());
    const V3 g = gravity_world().cast<T>();
    const Eigen::Quaternion<T> q_i_inv = q_i.conjugate();
    Eigen::Matrix<T, 15, 1> r;
    r.template segment<3>(0) = log_quaternion<T>(dR.conjugate() * q_i_inv * q_j);
    r.template segment<3>(3) = q_i_inv * (v_j - v_i - g * dt) - dv;
    r.template segment<3>(6) = q_i_inv * (p_j - p_i - v_i * dt - T(0.5) * g * dt * dt) - dp;
    r.template segment<3>(9) = bg_j - bg_i;
    r.template segment<3>(12) = ba_j - ba_i;
    Eigen::Map<Eigen::Matrix<T, 15, 1>> mapped_1(out); mapped_1 = sqrt_info.cast<T>() * r;
    return true;
  }
};

struct EncoderVelocityFunctor {
  Eigen::Vector3d v_meas;
  Eigen::Vector3d scale;  // sqrt(weight) / sigma

  template <typename T>
  bool operator()(const T* pose, const T* sb, T* out) const {
    using V3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const Eigen::Quaternion<T>> q(pose + 3);
    const Eigen::Map<const V3> v(sb);
    const V3 r = q.conjugate() * v - v_meas.cast<T>();
    for (int k = 0; k < 3; ++k) out[k] = r[k] * T(scale[k]);
    return true;
  }
};

struct WheelTurnRateFunctor {
  Eigen::Vector3d axis;    // the body's z axis in the IMU frame
  Eigen::Vector3d w_meas;  // mean gyro reading less the wheels' turn rate (IMU frame)
  double scale;            // sqrt(weight) / sigma

  template <typename T>
  bool operator()(const T* sb, T* out) const {
    T r = T(0);
    for (int k = 0; k < 3; ++k) r += T(axis[k]) * (T(w_meas[k]) - sb[3 + k]);
    out[0] = r * T(scale);
    return true;
  }
};

struct BiasPriorFunctor {
  Eigen::Vector3d b0;
  double scale;  // 1 / sigma
  int offset;    // 3: the gyro bias in the speed-bias block, 6: the accelerometer's

  template <typename T>
  bool operator()(const T* sb, T* out) const {
    for (int k = 0; k < 3; ++k) out[k] = (sb[offset + k] - T(b0[k])) * T(scale);
    return true;
  }
};

struct EncoderIncrementFunctor {
  Eigen::Vector3d dp_meas;
  Eigen::Vector3d scale;

  template <typename T>
  bool operator()(const T* pose_i, const T* pose_j, T* out) const {
    using V3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const V3> p_i(pose_i), p_j(pose_j);
    const Eigen::Map<const Eigen::Quaternion<T>> q_i(pose_i + 3);
    const V3 r = q_i.conjugate() * (p_j - p_i) - dp_meas.cast<T>();
    for (int k = 0; k < 3; ++k) out[k] = r[k] * T(scale[k]);
    return true;
  }
};

struct ReprojectionFunctor {
  Eigen::Vector2d uv_i, uv_j;
  Eigen::Matrix3d R_ic;
  Eigen::Vector3d t_ic;
  double sqrt_info;

  template <typename T>
  bool operator()(const T* pose_i, const T* pose_j, const T* inv_depth, T* out) const {
    using V3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const V3> p_i(pose_i), p_j(pose_j);
    const Eigen::Map<const Eigen::Quaternion<T>> q_i(pose_i + 3), q_j(pose_j + 3);
    const V3 P_ci = V3(T(uv_i.x()), T(uv_i.y()), T(1.0)) / inv_depth[0];
    const V3 P_w = q_i * (R_ic.cast<T>() * P_ci + t_ic.cast<T>()) + p_i;
    const V3 P_imu_j = q_j.conjugate() * (P_w - p_j);
    const V3 P_cj = R_ic.transpose().cast<T>() * (P_imu_j - t_ic.cast<T>());
    out[0] = (P_cj.x() / P_cj.z() - T(uv_j.x())) * T(sqrt_info);
    out[1] = (P_cj.y() / P_cj.z() - T(uv_j.y())) * T(sqrt_info);
    return true;
  }
};

}  // namespace

// --- PoseManifold -------------------------------------------------------------------------

bool PoseManifold::Plus(const double* x, const double* delta, double* x_plus_delta) const {
  const Eigen::Map<const Eigen::Vector3d> p(x), dp(delta), dtheta(delta + 3);
  const Eigen::Map<const Eigen::Quaterniond> q(x + 3);
  Eigen::Map<Eigen::Vector3d> mapped_2(x_plus_delta); mapped_2 = p + dp;
  Eigen::Map<Eigen::Quaterniond> mapped_3(x_plus_delta + 3); mapped_3 = (q * SO3::exp(dtheta).quaternion()).normalized();
  return true;
}

bool PoseManifold::PlusJacobian(const double* x, double* jacobian) const {
  Eigen::Map<Eigen::Matrix<double, 7, 6, Eigen::RowMajor>> J(jacobian);
  J.setZero();
  J.topLeftCorner<3, 3>().setIdentity();
  const Eigen::Map<const Eigen::Quaterniond> q(x + 3);
  // d(q * [dtheta / 2, 1]) / d(dtheta), rows x y z w.
  J.block<3, 3>(3, 3) = 0.5 * (q.w() * Eigen::Matrix3d::Identity() + hat(q.vec()));
  J.block<1, 3>(6, 3) = -0.5 * q.vec().transpose();
  return true;
}

bool PoseManifold::Minus(const double* y, const double* x, double* y_minus_x) const {
  const Eigen::Map<const Eigen::Vector3d> py(y), px(x);
  const Eigen::Map<const Eigen::Quaterniond> qy(y + 3), qx(x + 3);
  Eigen::Map<Eigen::Vector3d> mapped_4(y_minus_x); mapped_4 = py - px;
  Eigen::Map<Eigen::Vector3d> mapped_5(y_minus_x + 3); mapped_5 = SO3(qx.conjugate() * qy).log();
  return true;
}

bool PoseManifold::MinusJacobian(const double* x, double* jacobian) const {
  Eigen::Map<Eigen::Matrix<double, 6, 7, Eigen::RowMajor>> J(jacobian);
  J.setZero();
  J.topLeftCorner<3, 3>().setIdentity();
  const Eigen::Map<const Eigen::Quaterniond> q(x + 3);
  // d(2 vec(x^-1 * y)) / dy at y = x.
  J.block<3, 3>(3, 3) = 2.0 * (q.w() * Eigen::Matrix3d::Identity() - hat(q.vec()));
  J.block<3, 1>(3, 6) = -2.0 * q.vec();
  return true;
}

// --- factories ---------------------------------------------------------------------------

ceres::CostFunction* make_imu_factor(const ImuPreintegration* preintegration) {
  return new ceres::AutoDiffCostFunction<ImuFunctor, 15, 7, 9, 7, 9>(
      new ImuFunctor{preintegration, sqrt_information(preintegration->covariance())});
}

ceres::CostFunction* make_encoder_velocity_factor(const Eigen::Vector3d& v_imu_mps, const Eigen::Vector3d& sigma_mps,
                                                  double weight) {
  const Eigen::Vector3d scale = std::sqrt(std::max(weight, 0.0)) * sigma_mps.cwiseInverse();
  return new ceres::AutoDiffCostFunction<EncoderVelocityFunctor, 3, 7, 9>(new EncoderVelocityFunctor{v_imu_mps, scale});
}

ceres::CostFunction* make_wheel_turn_rate_factor(const Eigen::Vector3d& gyro_mean_radps,
                                                 const Eigen::Vector3d& omega_wheels_imu_radps,
                                                 const Eigen::Vector3d& body_up_imu, double sigma_radps, double weight) {
  const double scale = std::sqrt(std::max(weight, 0.0)) / sigma_radps;
  return new ceres::AutoDiffCostFunction<WheelTurnRateFunctor, 1, 9>(
      new WheelTurnRateFunctor{body_up_imu, gyro_mean_radps - omega_wheels_imu_radps, scale});
}

ceres::CostFunction* make_gyro_bias_prior_factor(const Eigen::Vector3d& bg0_radps, double sigma_radps) {
  return new ceres::AutoDiffCostFunction<BiasPriorFunctor, 3, 9>(new BiasPriorFunctor{bg0_radps, 1.0 / sigma_radps, 3});
}

ceres::CostFunction* make_accel_bias_prior_factor(const Eigen::Vector3d& ba0_mps2, double sigma_mps2) {
  return new ceres::AutoDiffCostFunction<BiasPriorFunctor, 3, 9>(new BiasPriorFunctor{ba0_mps2, 1.0 / sigma_mps2, 6});
}

ceres::CostFunction* make_encoder_increment_factor(const Eigen::Vector3d& dp_imu_i_m, const Eigen::Vector3d& sigma_m,
                                                   double weight) {
  const Eigen::Vector3d scale = std::sqrt(std::max(weight, 0.0)) * sigma_m.cwiseInverse();
  return new ceres::AutoDiffCostFunction<EncoderIncrementFunctor, 3, 7, 7>(
      new EncoderIncrementFunctor{dp_imu_i_m, scale});
}

ceres::CostFunction* make_reprojection_factor(const Eigen::Vector2d& uv_i, const Eigen::Vector2d& uv_j,
                                              const Eigen::Isometry3d& T_imu_camera, double sqrt_info) {
  return new ceres::AutoDiffCostFunction<ReprojectionFunctor, 2, 7, 7, 1>(new ReprojectionFunctor{
      uv_i, uv_j, T_imu_camera.linear(), T_imu_camera.translation(), sqrt_info});
}

// --- prior -------------------------------------------------------------------------------

PriorFactor::PriorFactor(std::shared_ptr<const PriorInfo> info) : info_(std::move(info)) {
  set_num_residuals(static_cast<int>(info_->r0.size()));
  for (int s : info_->ambient_sizes) mutable_parameter_block_sizes()->push_back(s);
}

bool PriorFactor::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const PriorInfo& I = *info_;
  const int m = static_cast<int>(I.r0.size());
  const int n = static_cast<int>(I.J.cols());
  Eigen::VectorXd dx(n);
  int col = 0;
  std::vector<Eigen::Matrix<double, 3, 4>> dtheta_dq(I.blocks.size());
  for (std::size_t b = 0; b < I.blocks.size(); ++b) {
    const double* x = parameters[b];
    const double* x0 = I.x0[b].data();
    if (I.is_pose[b]) {
      for (int k = 0; k < 3; ++k) dx[col + k] = x[k] - x0[k];
      const Eigen::Map<const Eigen::Quaterniond> q(x + 3), q0(x0 + 3);
      const Eigen::Quaterniond q0_inv = q0.conjugate();
      const Eigen::Quaterniond e = q0_inv * q;
      const double s = e.w() < 0.0 ? -1.0 : 1.0;
      dx.segment<3>(col + 3) = 2.0 * s * e.vec();
      // d vec(q0^-1 * q) / dq, columns x y z w.
      Eigen::Matrix<double, 3, 4> M;
      M.leftCols<3>() = q0_inv.w() * Eigen::Matrix3d::Identity() + hat(q0_inv.vec());
      M.col(3) = q0_inv.vec();
      dtheta_dq[b] = 2.0 * s * M;
    } else {
      for (int k = 0; k < I.tangent_sizes[b]; ++k) dx[col + k] = x[k] - x0[k];
    }
    col += I.tangent_sizes[b];
  }
  Eigen::Map<Eigen::VectorXd> mapped_6(residuals, m); mapped_6 = I.r0 + I.J * dx;
  if (jacobians) {
    col = 0;
    for (std::size_t b = 0; b < I.blocks.size(); ++b) {
      if (jacobians[b]) {
        Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> Jb(
            jacobians[b], m, I.ambient_sizes[b]);
        if (I.is_pose[b]) {
          Jb.leftCols<3>() = I.J.middleCols(col, 3);
          Jb.rightCols<4>() = I.J.middleCols(col + 3, 3) * dtheta_dq[b];
        } else {
          Jb = I.J.middleCols(col, I.tangent_sizes[b]);
        }
      }
      col += I.tangent_sizes[b];
    }
  }
  return true;
}

// --- marginalization ---------------------------------------------------------------------

std::shared_ptr<PriorInfo> marginalize(const std::vector<ResidualBlock>& residuals, const std::vector<double*>& drop,
                                       const std::function<const ceres::Manifold*(double*)>& manifold_of) {
  // Order: dropped blocks first, then the kept ones in order of appearance.
  struct BlockInfo {
    int ambient = 0, tangent = 0, offset = 0;
    const ceres::Manifold* manifold = nullptr;
  };
  std::map<double*, BlockInfo> info;
  std::vector<double*> order;
  const auto is_dropped = [&](double* b) { return std::find(drop.begin(), drop.end(), b) != drop.end(); };
  for (double* b : drop) {
    if (!info.count(b)) order.push_back(b), info[b] = {};
  }
  for (const ResidualBlock& r : residuals) {
    const auto& sizes = r.cost->parameter_block_sizes();
    for (std::size_t k = 0; k < r.blocks.size(); ++k) {
      double* b = r.blocks[k];
      if (!info.count(b)) {
        order.push_back(b);
        info[b] = {};
      }
      info[b].ambient = sizes[k];
    }
  }
  int offset = 0, m_size = 0;
  for (double* b : order) {
    BlockInfo& bi = info[b];
    bi.manifold = manifold_of(b);
    bi.tangent = bi.manifold ? bi.manifold->TangentSize() : bi.ambient;
    bi.offset = offset;
    offset += bi.tangent;
    if (is_dropped(b)) m_size += bi.tangent;
  }
  const int n = offset;
  const int r_size = n - m_size;
  if (r_size <= 0) return nullptr;

  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
  for (const ResidualBlock& r : residuals) {
    const int rows = r.cost->num_residuals();
    const auto& sizes = r.cost->parameter_block_sizes();
    std::vector<const double*> params(r.blocks.begin(), r.blocks.end());
    std::vector<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> jac(r.blocks.size());
    std::vector<double*> jac_ptr(r.blocks.size());
    for (std::size_t k = 0; k < r.blocks.size(); ++k) {
      jac[k].resize(rows, sizes[k]);
      jac_ptr[k] = jac[k].data();
    }
    Eigen::VectorXd res(rows);
    if (!r.cost->Evaluate(params.data(), res.data(), jac_ptr.data())) continue;
    // Robust loss: scale as Ceres' corrector does to first order (sqrt(rho') on both).
    double w = 1.0;
    if (r.loss) {
      double rho[3];
      r.loss->Evaluate(res.squaredNorm(), rho);
      w = std::sqrt(std::max(rho[1], 0.0));
    }
    std::vector<Eigen::MatrixXd> Jl(r.blocks.size());
    for (std::size_t k = 0; k < r.blocks.size(); ++k) {
      const BlockInfo& bi = info[r.blocks[k]];
      if (bi.manifold) {
        Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> P(bi.ambient, bi.tangent);
        bi.manifold->PlusJacobian(r.blocks[k], P.data());
        Jl[k] = w * jac[k] * P;
      } else {
        Jl[k] = w * jac[k];
      }
    }
    res *= w;
    for (std::size_t a = 0; a < r.blocks.size(); ++a) {
      const BlockInfo& ba = info[r.blocks[a]];
      g.segment(ba.offset, ba.tangent) += Jl[a].transpose() * res;
      for (std::size_t c = 0; c < r.blocks.size(); ++c) {
        const BlockInfo& bc = info[r.blocks[c]];
        H.block(ba.offset, bc.offset, ba.tangent, bc.tangent) += Jl[a].transpose() * Jl[c];
      }
    }
  }

  // Schur complement on the dropped blocks (pseudo-inverse of their Hessian).
  const Eigen::MatrixXd Hmm = 0.5 * (H.topLeftCorner(m_size, m_size) + H.topLeftCorner(m_size, m_size).transpose());
  Eigen::MatrixXd Hmm_inv = Eigen::MatrixXd::Zero(m_size, m_size);
  if (m_size > 0) {
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Hmm);
    const Eigen::VectorXd ev = es.eigenvalues();
    const double eps = 1e-8 * std::max(1.0, ev.maxCoeff());
    const Eigen::VectorXd inv = (ev.array() > eps).select(ev.array().inverse(), 0.0);
    Hmm_inv = es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose();
  }
  const Eigen::MatrixXd Hrm = H.block(m_size, 0, r_size, m_size);
  const Eigen::MatrixXd Hrr = H.bottomRightCorner(r_size, r_size);
  Eigen::MatrixXd S = Hrr - Hrm * Hmm_inv * Hrm.transpose();
  const Eigen::VectorXd gs = g.tail(r_size) - Hrm * Hmm_inv * g.head(m_size);
  S = 0.5 * (S + S.transpose());

  // S = J^T J and J^T r0 = gs, from the eigen-decomposition of S.
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(S);
  const Eigen::VectorXd ev = es.eigenvalues();
  const double eps = 1e-8 * std::max(1.0, ev.maxCoeff());
  const Eigen::VectorXd s = (ev.array() > eps).select(ev.array(), 0.0);
  const Eigen::VectorXd s_sqrt = s.cwiseSqrt();
  const Eigen::VectorXd s_inv_sqrt = (ev.array() > eps).select(ev.array().inverse().sqrt(), 0.0);

  auto prior = std::make_shared<PriorInfo>();
  prior->J = s_sqrt.asDiagonal() * es.eigenvectors().transpose();
  prior->r0 = s_inv_sqrt.asDiagonal() * es.eigenvectors().transpose() * gs;
  for (double* b : order) {
    if (is_dropped(b)) continue;
    const BlockInfo& bi = info[b];
    prior->blocks.push_back(b);
    prior->ambient_sizes.push_back(bi.ambient);
    prior->tangent_sizes.push_back(bi.tangent);
    prior->is_pose.push_back(bi.manifold != nullptr);
    prior->x0.emplace_back(b, b + bi.ambient);
  }
  return prior;
}

}  // namespace slam::vio::internal
