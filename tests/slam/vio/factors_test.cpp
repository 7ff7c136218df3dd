// The sliding window's factors: every residual's Jacobian (as Ceres evaluates it, through the
// pose manifold) against central differences on the manifold; the pose manifold itself; the
// marginalization prior against the full problem's Schur complement, and a linear-Gaussian toy
// where solving with the prior equals solving the full problem.
#include "factors.hpp"

#include <gtest/gtest.h>

#include <memory>
#include <random>

#include "slam/geometry/so3.hpp"

namespace slam::vio::internal {
namespace {

using geometry::SO3;
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct Block {
  std::vector<double> x;
  const ceres::Manifold* manifold = nullptr;
  int tangent() const { return manifold ? manifold->TangentSize() : static_cast<int>(x.size()); }
};

const PoseManifold kPoseManifold;

Block pose_block(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Quaterniond q = SO3::exp(Eigen::Vector3d(n(rng), n(rng), n(rng))).quaternion();
  return {{n(rng), n(rng), n(rng), q.x(), q.y(), q.z(), q.w()}, &kPoseManifold};
}
Block vector_block(std::mt19937& rng, int size, double sigma) {
  std::normal_distribution<double> n(0.0, sigma);
  Block b;
  for (int k = 0; k < size; ++k) b.x.push_back(n(rng));
  return b;
}

Eigen::VectorXd evaluate(const ceres::CostFunction& cost, const std::vector<Block>& blocks) {
  std::vector<const double*> p;
  for (const auto& b : blocks) p.push_back(b.x.data());
  Eigen::VectorXd r(cost.num_residuals());
  EXPECT_TRUE(cost.Evaluate(p.data(), r.data(), nullptr));
  return r;
}

// Ceres' Jacobian of block k times the manifold's PlusJacobian: d r / d delta.
Eigen::MatrixXd tangent_jacobian(const ceres::CostFunction& cost, const std::vector<Block>& blocks, std::size_t k) {
  std::vector<const double*> p;
  for (const auto& b : blocks) p.push_back(b.x.data());
  std::vector<RowMatrix> J(blocks.size());
  std::vector<double*> Jp;
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    J[i].resize(cost.num_residuals(), static_cast<int>(blocks[i].x.size()));
    Jp.push_back(J[i].data());
  }
  Eigen::VectorXd r(cost.num_residuals());
  EXPECT_TRUE(cost.Evaluate(p.data(), r.data(), Jp.data()));
  if (!blocks[k].manifold) return J[k];
  RowMatrix P(blocks[k].x.size(), blocks[k].tangent());
  blocks[k].manifold->PlusJacobian(blocks[k].x.data(), P.data());
  return J[k] * P;
}

Eigen::MatrixXd numeric_jacobian(const ceres::CostFunction& cost, std::vector<Block> blocks, std::size_t k) {
  const double h = 1e-6;
  const Block base = blocks[k];
  Eigen::MatrixXd J(cost.num_residuals(), base.tangent());
  for (int c = 0; c < base.tangent(); ++c) {
    Eigen::VectorXd d = Eigen::VectorXd::Zero(base.tangent());
    Eigen::VectorXd r[2];
    for (int s = 0; s < 2; ++s) {
      d[c] = s == 0 ? h : -h;
      if (base.manifold) {
        base.manifold->Plus(base.x.data(), d.data(), blocks[k].x.data());
      } else {
        for (int i = 0; i < base.tangent(); ++i) blocks[k].x[i] = base.x[i] + d[i];
      }
      r[s] = evaluate(cost, blocks);
    }
    J.col(c) = (r[0] - r[1]) / (2 * h);
  }
  return J;
}

void expect_jacobians_match(const ceres::CostFunction& cost, const std::vector<Block>& blocks, double tol = 1e-6) {
  for (std::size_t k = 0; k < blocks.size(); ++k) {
    const Eigen::MatrixXd a = tangent_jacobian(cost, blocks, k);
    const Eigen::MatrixXd n = numeric_jacobian(cost, blocks, k);
    EXPECT_LT((a - n).norm(), tol * std::max(1.0, n.norm())) << "block " << k << "\nanalytic\n"
                                                             << a << "\nnumeric\n"
                                                             << n;
  }
}

ImuPreintegration make_preintegration() {
  ImuOptions o;
  ImuPreintegration pre(api::Time::from_ns(0), Eigen::Vector3d(0.01, 0.0, -0.01), Eigen::Vector3d(0.0, 0.05, 0.0), o);
  for (int k = 0; k <= 40; ++k) {
    const double t = k * 0.005;
    pre.add({api::Time::from_ns(static_cast<std::int64_t>(k) * 5000000),
             Eigen::Vector3d(0.3 * std::sin(3 * t), 0.2, 0.5 * std::cos(2 * t)),
             Eigen::Vector3d(0.5 + std::sin(4 * t), -0.3, 9.81 + 0.2 * std::cos(t))});
  }
  return pre;
}

TEST(PoseManifold, PlusMinusAndJacobiansAreConsistent) {
  std::mt19937 rng(1);
  for (int trial = 0; trial < 5; ++trial) {
    const Block x = pose_block(rng);
    const Eigen::Matrix<double, 6, 1> d = (Eigen::Matrix<double, 6, 1>() << 0.1, -0.2, 0.3, 0.2, -0.1, 0.05).finished();
    double y[7], back[6];
    kPoseManifold.Plus(x.x.data(), d.data(), y);
    kPoseManifold.Minus(y, x.x.data(), back);
    for (int k = 0; k < 6; ++k) EXPECT_NEAR(back[k], d[k], 1e-12);
    // PlusJacobian vs differences of Plus.
    RowMatrix P(7, 6), M(6, 7);
    kPoseManifold.PlusJacobian(x.x.data(), P.data());
    kPoseManifold.MinusJacobian(x.x.data(), M.data());
    const double h = 1e-7;
    for (int c = 0; c < 6; ++c) {
      Eigen::Matrix<double, 6, 1> e = Eigen::Matrix<double, 6, 1>::Zero();
      e[c] = h;
      double yp[7], ym[7];
      kPoseManifold.Plus(x.x.data(), e.data(), yp);
      e[c] = -h;
      kPoseManifold.Plus(x.x.data(), e.data(), ym);
      for (int r = 0; r < 7; ++r) EXPECT_NEAR((yp[r] - ym[r]) / (2 * h), P(r, c), 1e-7);
    }
    EXPECT_LT((M * P - Eigen::Matrix<double, 6, 6>::Identity()).norm(), 1e-12);
  }
}

TEST(Factors, ImuResidualJacobiansMatchNumeric) {
  std::mt19937 rng(2);
  const ImuPreintegration pre = make_preintegration();
  std::unique_ptr<ceres::CostFunction> cost(make_imu_factor(&pre));
  ASSERT_EQ(cost->num_residuals(), 15);
  for (int trial = 0; trial < 3; ++trial) {
    std::vector<Block> b{pose_block(rng), vector_block(rng, 9, 0.3), pose_block(rng), vector_block(rng, 9, 0.3)};
    expect_jacobians_match(*cost, b, 1e-5);
  }
}

TEST(Factors, ImuResidualIsZeroOnThePredictedState) {
  const ImuPreintegration pre = make_preintegration();
  std::unique_ptr<ceres::CostFunction> cost(make_imu_factor(&pre));
  const SO3 R0 = SO3::exp(Eigen::Vector3d(0.1, 0.2, -0.3));
  const Eigen::Vector3d p0(1, 2, 3), v0(0.5, -0.2, 0.1);
  SO3 R1;
  Eigen::Vector3d p1, v1;
  pre.predict(R0, p0, v0, gravity_world(), &R1, &p1, &v1);
  const auto pose = [](const SO3& R, const Eigen::Vector3d& p) {
    const auto& q = R.quaternion();
    return Block{{p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w()}, &kPoseManifold};
  };
  const auto sb = [&](const Eigen::Vector3d& v) {
    Block b;
    b.x = {v.x(), v.y(), v.z()};
    for (int k = 0; k < 3; ++k) b.x.push_back(pre.gyro_bias_radps()[k]);
    for (int k = 0; k < 3; ++k) b.x.push_back(pre.accel_bias_mps2()[k]);
    return b;
  };
  const Eigen::VectorXd r = evaluate(*cost, {pose(R0, p0), sb(v0), pose(R1, p1), sb(v1)});
  EXPECT_LT(r.norm(), 1e-6) << r.transpose();
}

TEST(Factors, EncoderResidualJacobiansMatchNumericAndScaleWithPhi) {
  std::mt19937 rng(3);
  std::unique_ptr<ceres::CostFunction> vel(
      make_encoder_velocity_factor(Eigen::Vector3d(0.4, 0.01, 0.0), Eigen::Vector3d(0.02, 0.05, 0.05), 0.7));
  std::unique_ptr<ceres::CostFunction> inc(
      make_encoder_increment_factor(Eigen::Vector3d(0.1, 0.0, 0.0), Eigen::Vector3d(0.01, 0.02, 0.02), 0.7));
  std::vector<Block> bv{pose_block(rng), vector_block(rng, 9, 0.5)};
  std::vector<Block> bi{pose_block(rng), pose_block(rng)};
  expect_jacobians_match(*vel, bv);
  expect_jacobians_match(*inc, bi);
  // phi multiplies the information: the residual scales with sqrt(phi), phi = 0 removes it.
  std::unique_ptr<ceres::CostFunction> vel1(
      make_encoder_velocity_factor(Eigen::Vector3d(0.4, 0.01, 0.0), Eigen::Vector3d(0.02, 0.05, 0.05), 1.0));
  std::unique_ptr<ceres::CostFunction> vel0(
      make_encoder_velocity_factor(Eigen::Vector3d(0.4, 0.01, 0.0), Eigen::Vector3d(0.02, 0.05, 0.05), 0.0));
  EXPECT_NEAR(evaluate(*vel, bv).squaredNorm(), 0.7 * evaluate(*vel1, bv).squaredNorm(), 1e-9);
  EXPECT_EQ(evaluate(*vel0, bv).norm(), 0.0);
}

TEST(Factors, WheelTurnRateComparesTheGyroAboutTheBodysVerticalOnlyAndScalesWithPhi) {
  std::mt19937 rng(5);
  const Eigen::Vector3d up = Eigen::Vector3d(0.1, -0.2, 1.0).normalized();
  const Eigen::Vector3d gyro(0.03, -0.02, 0.31), wheels = 0.3 * up;
  std::unique_ptr<ceres::CostFunction> f(make_wheel_turn_rate_factor(gyro, wheels, up, 0.01, 0.5));
  std::vector<Block> b{vector_block(rng, 9, 0.01)};
  expect_jacobians_match(*f, b);
  // The bias that explains the gyro's excess over the wheels' turn rate about `up`: no residual,
  // whatever the bias across it (the wheels see no turn about other axes).
  const Eigen::Vector3d across = up.cross(Eigen::Vector3d::UnitX()).normalized();
  const Eigen::Vector3d bg = up * up.dot(gyro - wheels) + 0.05 * across;
  std::copy(bg.data(), bg.data() + 3, b[0].x.begin() + 3);
  EXPECT_NEAR(evaluate(*f, b)[0], 0.0, 1e-12);
  // 1e-3 rad/s more bias about `up`: 1e-3 / sigma * sqrt(phi).
  const Eigen::Vector3d bg2 = bg + 1e-3 * up;
  std::copy(bg2.data(), bg2.data() + 3, b[0].x.begin() + 3);
  EXPECT_NEAR(evaluate(*f, b)[0], -1e-3 / 0.01 * std::sqrt(0.5), 1e-9);
  std::unique_ptr<ceres::CostFunction> f0(make_wheel_turn_rate_factor(gyro, wheels, up, 0.01, 0.0));
  EXPECT_EQ(evaluate(*f0, b)[0], 0.0);
}

TEST(Factors, GyroBiasPriorPullsTowardsTheRestBias) {
  std::mt19937 rng(6);
  const Eigen::Vector3d bg0(0.002, -0.001, 0.0015);
  std::unique_ptr<ceres::CostFunction> f(make_gyro_bias_prior_factor(bg0, 2e-4));
  std::vector<Block> b{vector_block(rng, 9, 0.01)};
  expect_jacobians_match(*f, b);
  std::copy(bg0.data(), bg0.data() + 3, b[0].x.begin() + 3);
  EXPECT_NEAR(evaluate(*f, b).norm(), 0.0, 1e-12);
  b[0].x[5] += 4e-4;  // z off by 2 sigma
  EXPECT_NEAR(evaluate(*f, b)[2], 2.0, 1e-9);
}

TEST(Factors, AccelBiasPriorPullsTowardsTheLevelStartBiasAndLeavesTheGyroBias) {
  std::mt19937 rng(7);
  const Eigen::Vector3d ba0(0.02, -0.015, 0.03);
  std::unique_ptr<ceres::CostFunction> f(make_accel_bias_prior_factor(ba0, 0.03));
  std::vector<Block> b{vector_block(rng, 9, 0.01)};
  expect_jacobians_match(*f, b);
  std::copy(ba0.data(), ba0.data() + 3, b[0].x.begin() + 6);
  EXPECT_NEAR(evaluate(*f, b).norm(), 0.0, 1e-12);
  b[0].x[3] += 1.0;  // the gyro bias is not its business
  b[0].x[7] += 0.06;  // y off by 2 sigma
  const Eigen::VectorXd r = evaluate(*f, b);
  EXPECT_NEAR(r[0], 0.0, 1e-12);
  EXPECT_NEAR(r[1], 2.0, 1e-9);
}

TEST(Factors, ReprojectionJacobiansMatchNumericAndResidualVanishesOnTruth) {
  std::mt19937 rng(4);
  Eigen::Isometry3d T_imu_camera = Eigen::Isometry3d::Identity();
  T_imu_camera.linear() = SO3::exp(Eigen::Vector3d(-1.9, 0.0, -1.57)).matrix();
  T_imu_camera.translation() = Eigen::Vector3d(0.05, -0.02, 0.01);
  // Truth: a point 4 m in front of camera i, camera j moved a little.
  Block pi{{0, 0, 0, 0, 0, 0, 1}, &kPoseManifold};
  const Eigen::Quaterniond qj = SO3::exp(Eigen::Vector3d(0.02, -0.01, 0.05)).quaternion();
  Block pj{{0.3, 0.1, -0.05, qj.x(), qj.y(), qj.z(), qj.w()}, &kPoseManifold};
  const Eigen::Vector3d P_ci(0.4, -0.3, 4.0);
  const Eigen::Vector3d P_w = T_imu_camera * P_ci;
  const Eigen::Vector3d P_cj = T_imu_camera.inverse() * (qj.conjugate() * (P_w - Eigen::Vector3d(0.3, 0.1, -0.05)));
  const Eigen::Vector2d uv_i = P_ci.head<2>() / P_ci.z(), uv_j = P_cj.head<2>() / P_cj.z();
  std::unique_ptr<ceres::CostFunction> cost(make_reprojection_factor(uv_i, uv_j, T_imu_camera, 615.0 / 1.5));
  Block rho{{1.0 / P_ci.z()}, nullptr};
  EXPECT_LT(evaluate(*cost, {pi, pj, rho}).norm(), 1e-9);
  rho.x[0] = 0.3;
  expect_jacobians_match(*cost, {pi, pj, rho});
  expect_jacobians_match(*cost, {pose_block(rng), pose_block(rng), rho}, 1e-5);
}

TEST(Factors, PriorJacobiansMatchNumeric) {
  std::mt19937 rng(5);
  auto info = std::make_shared<PriorInfo>();
  Block a = pose_block(rng), b = vector_block(rng, 9, 1.0);
  std::vector<Block> blocks{a, b};
  for (auto& blk : blocks) {
    info->blocks.push_back(blk.x.data());
    info->ambient_sizes.push_back(static_cast<int>(blk.x.size()));
    info->tangent_sizes.push_back(blk.tangent());
    info->is_pose.push_back(blk.manifold != nullptr);
    info->x0.push_back(blk.x);
  }
  std::normal_distribution<double> n(0.0, 1.0);
  info->J = Eigen::MatrixXd::NullaryExpr(15, 15, [&]() { return n(rng); });
  info->r0 = Eigen::VectorXd::NullaryExpr(15, [&]() { return n(rng); });
  PriorFactor prior(info);
  // At the linearization point the residual is r0; away from it the Jacobians still match.
  EXPECT_LT((evaluate(prior, blocks) - info->r0).norm(), 1e-12);
  const Eigen::Matrix<double, 6, 1> d = (Eigen::Matrix<double, 6, 1>() << 0.1, 0.2, -0.1, 0.1, -0.2, 0.1).finished();
  kPoseManifold.Plus(a.x.data(), d.data(), blocks[0].x.data());
  for (auto& v : blocks[1].x) v += 0.1;
  expect_jacobians_match(prior, blocks);
  // And at x0 the tangent Jacobian is J itself.
  blocks = {a, b};
  Eigen::MatrixXd J(15, 15);
  J << tangent_jacobian(prior, blocks, 0), tangent_jacobian(prior, blocks, 1);
  EXPECT_LT((J - info->J).norm(), 1e-9);
}

// A small window: three frames (pose, speed-bias) tied by IMU and encoder factors, two points
// seen from all three; drop frame 0 and the point anchored there.
struct ToyWindow {
  std::vector<ImuPreintegration> pre;
  std::vector<std::vector<double>> pose, sb;
  std::vector<double> rho{0.25, 0.4};
  std::vector<std::unique_ptr<ceres::CostFunction>> costs;
  std::unique_ptr<ceres::LossFunction> huber = std::make_unique<ceres::HuberLoss>(1.0);
  std::vector<ResidualBlock> residuals;
  Eigen::Isometry3d T_ic = Eigen::Isometry3d::Identity();

  ToyWindow() {
    std::mt19937 rng(6);
    std::normal_distribution<double> n(0.0, 0.01);
    pre.reserve(2);
    for (int k = 0; k < 2; ++k) pre.push_back(make_preintegration());
    for (int f = 0; f < 3; ++f) {
      const Eigen::Quaterniond q = SO3::exp(Eigen::Vector3d(n(rng), n(rng), 0.05 * f)).quaternion();
      pose.push_back({0.1 * f + n(rng), n(rng), n(rng), q.x(), q.y(), q.z(), q.w()});
      sb.push_back({0.5 + n(rng), n(rng), n(rng), n(rng), n(rng), n(rng), n(rng), n(rng), n(rng)});
    }
    for (int k = 0; k < 2; ++k) {
      add(make_imu_factor(&pre[k]), nullptr, {pose[k].data(), sb[k].data(), pose[k + 1].data(), sb[k + 1].data()});
    }
    for (int f = 0; f < 3; ++f) {
      add(make_encoder_velocity_factor(Eigen::Vector3d(0.5, 0, 0), Eigen::Vector3d(0.02, 0.05, 0.05), 0.8), nullptr,
          {pose[f].data(), sb[f].data()});
    }
    // Point 0 anchored in frame 0, point 1 in frame 1; the observations are slightly off.
    const Eigen::Vector2d uv[2] = {{0.1, -0.05}, {-0.2, 0.1}};
    for (int f = 1; f < 3; ++f) {
      add(make_reprojection_factor(uv[0], uv[0] + Eigen::Vector2d(-0.02 * f, 0.001), T_ic, 400.0), huber.get(),
          {pose[0].data(), pose[f].data(), &rho[0]});
    }
    add(make_reprojection_factor(uv[1], uv[1] + Eigen::Vector2d(-0.03, 0.002), T_ic, 400.0), huber.get(),
        {pose[1].data(), pose[2].data(), &rho[1]});
  }
  void add(ceres::CostFunction* c, ceres::LossFunction* loss, std::vector<double*> blocks) {
    costs.emplace_back(c);
    residuals.push_back({c, loss, std::move(blocks)});
  }
  const ceres::Manifold* manifold_of(double* b) const {
    for (const auto& p : pose) {
      if (b == p.data()) return &kPoseManifold;
    }
    return nullptr;
  }
};

TEST(Marginalization, PriorEqualsSchurComplementOfTheFullProblem) {
  ToyWindow w;
  const std::vector<double*> drop{w.pose[0].data(), w.sb[0].data(), &w.rho[0]};
  // Only the residuals touching the dropped blocks go into the marginalization.
  std::vector<ResidualBlock> touching;
  for (const auto& r : w.residuals) {
    bool t = false;
    for (double* b : r.blocks) t |= std::find(drop.begin(), drop.end(), b) != drop.end();
    if (t) touching.push_back(r);
  }
  const auto prior = marginalize(touching, drop, [&](double* b) { return w.manifold_of(b); });
  ASSERT_TRUE(prior);

  // Independent: numeric Jacobians of every touching residual over all blocks, H and g, Schur.
  std::vector<double*> order = drop;
  for (double* b : prior->blocks) order.push_back(b);
  std::vector<int> offset, tangent;
  int n = 0;
  const auto size_of = [&](double* b) { return w.manifold_of(b) ? 7 : (b == &w.rho[0] || b == &w.rho[1] ? 1 : 9); };
  for (double* b : order) {
    offset.push_back(n);
    tangent.push_back(w.manifold_of(b) ? 6 : size_of(b));
    n += tangent.back();
  }
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
  for (const auto& r : touching) {
    std::vector<Block> blocks;
    for (double* b : r.blocks) blocks.push_back({std::vector<double>(b, b + size_of(b)), w.manifold_of(b)});
    Eigen::VectorXd res = evaluate(*r.cost, blocks);
    double s = 1.0;
    if (r.loss) {
      double rho[3];
      r.loss->Evaluate(res.squaredNorm(), rho);
      s = std::sqrt(rho[1]);
    }
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(res.size(), n);
    for (std::size_t k = 0; k < r.blocks.size(); ++k) {
      const auto it = std::find(order.begin(), order.end(), r.blocks[k]);
      const int i = static_cast<int>(it - order.begin());
      J.middleCols(offset[i], tangent[i]) = s * numeric_jacobian(*r.cost, blocks, k);
    }
    H += J.transpose() * J;
    g += J.transpose() * (s * res);
  }
  const int m = 6 + 9 + 1;
  const Eigen::MatrixXd Hmm = H.topLeftCorner(m, m);
  const Eigen::MatrixXd Hrm = H.bottomLeftCorner(n - m, m);
  const Eigen::MatrixXd S = H.bottomRightCorner(n - m, n - m) - Hrm * Hmm.inverse() * Hrm.transpose();
  const Eigen::VectorXd gs = g.tail(n - m) - Hrm * Hmm.inverse() * g.head(m);

  // The prior at its linearization point: Hessian J^T J and gradient J^T r0.
  const Eigen::MatrixXd Hp = prior->J.transpose() * prior->J;
  const Eigen::VectorXd gp = prior->J.transpose() * prior->r0;
  EXPECT_LT((Hp - S).norm(), 1e-5 * S.norm()) << "max |diff| " << (Hp - S).cwiseAbs().maxCoeff();
  EXPECT_LT((gp - gs).norm(), 1e-5 * std::max(1.0, gs.norm()));
  // And Ceres sees the same through PriorFactor (tangent Jacobians at x0 = J).
  PriorFactor factor(prior);
  std::vector<Block> pb;
  for (std::size_t k = 0; k < prior->blocks.size(); ++k) {
    pb.push_back({prior->x0[k], prior->is_pose[k] ? &kPoseManifold : nullptr});
  }
  EXPECT_LT((evaluate(factor, pb) - prior->r0).norm(), 1e-12);
  int col = 0;
  for (std::size_t k = 0; k < pb.size(); ++k) {
    const Eigen::MatrixXd Jk = tangent_jacobian(factor, pb, k);
    EXPECT_LT((Jk - prior->J.middleCols(col, Jk.cols())).norm(), 1e-9);
    col += static_cast<int>(Jk.cols());
  }
}

// r = sqrt_info * (A x_i + B x_j - z) on 2-vectors.
class LinearFactor final : public ceres::SizedCostFunction<2, 2, 2> {
 public:
  LinearFactor(const Eigen::Matrix2d& A, const Eigen::Matrix2d& B, const Eigen::Vector2d& z) : A_(A), B_(B), z_(z) {}
  bool Evaluate(double const* const* p, double* r, double** J) const override {
    const Eigen::Map<const Eigen::Vector2d> xi(p[0]), xj(p[1]);
    Eigen::Map<Eigen::Vector2d> mapped_1(r); mapped_1 = A_ * xi + B_ * xj - z_;
    if (J) {
      if (J[0]) {
        Eigen::Map<Eigen::Matrix<double, 2, 2, Eigen::RowMajor>> mapped_2(J[0]); mapped_2 = A_;
      }
      if (J[1]) {
        Eigen::Map<Eigen::Matrix<double, 2, 2, Eigen::RowMajor>> mapped_3(J[1]); mapped_3 = B_;
      }
    }
    return true;
  }

 private:
  Eigen::Matrix2d A_, B_;
  Eigen::Vector2d z_;
};

class UnaryFactor final : public ceres::SizedCostFunction<2, 2> {
 public:
  explicit UnaryFactor(const Eigen::Vector2d& z) : z_(z) {}
  bool Evaluate(double const* const* p, double* r, double** J) const override {
    Eigen::Map<Eigen::Vector2d> mapped_4(r); mapped_4 = 3.0 * (Eigen::Map<const Eigen::Vector2d>(p[0]) - z_);
    if (J && J[0]) {
      Eigen::Map<Eigen::Matrix<double, 2, 2, Eigen::RowMajor>> mapped_5(J[0]); mapped_5 = 3.0 * Eigen::Matrix2d::Identity();
    }
    return true;
  }

 private:
  Eigen::Vector2d z_;
};

TEST(Marginalization, LinearGaussianSolutionWithThePriorEqualsTheFullSolution) {
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0.0, 1.0);
  const auto mat = [&]() { return Eigen::Matrix2d(Eigen::Matrix2d::NullaryExpr([&]() { return n(rng); })); };
  const auto vec = [&]() { return Eigen::Vector2d(n(rng), n(rng)); };
  // Chain x0 - x1 - x2 - x3 plus a unary on x0 and a loop x0 - x2.
  std::vector<std::unique_ptr<ceres::CostFunction>> costs;
  std::vector<std::pair<int, int>> pairs{{0, 1}, {1, 2}, {2, 3}, {0, 2}};
  for (std::size_t k = 0; k < pairs.size(); ++k) costs.emplace_back(new LinearFactor(mat(), mat(), vec()));
  costs.emplace_back(new UnaryFactor(vec()));
  const auto build = [&](std::vector<Eigen::Vector2d>& x, ceres::Problem& problem, bool with_x0) {
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      if (!with_x0 && pairs[k].first == 0) continue;
      problem.AddResidualBlock(costs[k].get(), nullptr, x[pairs[k].first].data(), x[pairs[k].second].data());
    }
    if (with_x0) problem.AddResidualBlock(costs.back().get(), nullptr, x[0].data());
  };
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.function_tolerance = 1e-16;
  so.gradient_tolerance = 1e-16;
  so.parameter_tolerance = 1e-16;
  ceres::Solver::Summary summary;

  std::vector<Eigen::Vector2d> full(4, Eigen::Vector2d::Zero());
  {
    ceres::Problem problem(po);
    build(full, problem, true);
    ceres::Solve(so, &problem, &summary);
  }
  // Marginalize x0 at an arbitrary linearization point (the problem is linear: exact anyway).
  std::vector<Eigen::Vector2d> x(4);
  for (auto& v : x) v = vec();
  std::vector<ResidualBlock> touching;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    if (pairs[k].first == 0) touching.push_back({costs[k].get(), nullptr, {x[0].data(), x[pairs[k].second].data()}});
  }
  touching.push_back({costs.back().get(), nullptr, {x[0].data()}});
  const auto prior = marginalize(touching, {x[0].data()}, [](double*) { return nullptr; });
  ASSERT_TRUE(prior);
  PriorFactor prior_factor(prior);
  {
    ceres::Problem problem(po);
    build(x, problem, false);
    problem.AddResidualBlock(&prior_factor, nullptr, prior->blocks);
    ceres::Solve(so, &problem, &summary);
  }
  for (int k = 1; k < 4; ++k) EXPECT_LT((x[k] - full[k]).norm(), 1e-8) << "x" << k;
}

}  // namespace
}  // namespace slam::vio::internal
