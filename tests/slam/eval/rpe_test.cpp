#include "slam/eval/rpe.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "eval_test_util.hpp"
#include "slam/eval/association.hpp"
#include "slam/eval/error.hpp"

namespace slam::eval {
namespace {

using testing::moved;
using testing::some_rigid_transform;

constexpr double kRadToDeg = 180.0 / std::numbers::pi;

/// A pose at exactly t0 + i * step_ns.
api::StampedPose pose_ns(std::int64_t t_ns, const Eigen::Vector3d& p, double yaw_rad = 0.0) {
  api::StampedPose pose;
  pose.t = api::Time::from_ns(t_ns);
  pose.p = p;
  const Eigen::Quaterniond q(Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()));
  pose.q_xyzw = Eigen::Vector4d(q.x(), q.y(), q.z(), q.w());
  return pose;
}

constexpr std::int64_t kT0 = 100'000'000'000;  // 100 s
constexpr std::int64_t kStep = 100'000'000;    // 10 Hz

/// 51 poses, 0 to 5 s at 10 Hz, moving along x at `speed` (m/s) without turning.
std::vector<api::StampedPose> straight(double speed) {
  std::vector<api::StampedPose> out;
  for (int i = 0; i <= 50; ++i) out.push_back(pose_ns(kT0 + i * kStep, {speed * 0.1 * i, 0, 0}));
  return out;
}

TEST(RpeTest, ConstantDriftGivesKnownTranslationalError) {
  // Ground truth 0.5 m/s along x; the estimate 0.52 m/s: over every 1 s pair it travels 0.02 m
  // too far. ominus(est_j, est_i) = -0.52 m, ominus(gt_j, gt_i) = -0.5 m, error = 0.02 m.
  // Pairs: i = 0..39 with j = i + 10 (i = 40 gives j = 50, the last pose, which the script drops;
  // beyond that the nearest pose to t_i + 1 s is the last too): 40 pairs.
  const RpeResult r = evaluate_rpe(straight(0.5), straight(0.52));
  ASSERT_EQ(r.pairs.size(), 40u);
  EXPECT_EQ(r.pairs.front().est_first, 0u);
  EXPECT_EQ(r.pairs.front().est_second, 10u);
  EXPECT_EQ(r.pairs.back().est_first, 39u);
  EXPECT_NEAR(r.trans_m.rmse, 0.02, 1e-12);
  EXPECT_NEAR(r.trans_m.mean, 0.02, 1e-12);
  EXPECT_NEAR(r.trans_m.median, 0.02, 1e-12);
  EXPECT_NEAR(r.trans_m.max, 0.02, 1e-12);
  EXPECT_NEAR(r.rot_deg.rmse, 0.0, 1e-9);
  EXPECT_NEAR(r.gt_max_time_difference_s, 0.2, 1e-15);  // 2 x the median interval of 0.1 s
}

TEST(RpeTest, ConstantDriftWhileTurningIsMeasuredInTheBodyFrame) {
  // Both drive on circles at yaw rate w = 0.5 rad/s, the ground truth at v = 0.5 m/s, the estimate
  // at v + d: the estimate's circle is (v + d) / v times larger. Over 1 s both turn by w, and the
  // relative translations are chords 2 r sin(w / 2) with r = v / w resp. (v + d) / w, in the same
  // direction of the body frame. Error = d * 2 sin(w / 2) / w = 0.02 * 4 sin(0.25) m.
  const double w = 0.5;
  auto circle = [&](double v) {
    std::vector<api::StampedPose> out;
    for (int i = 0; i <= 50; ++i) {
      const double t = 0.1 * i;
      const double r = v / w;
      out.push_back(
          pose_ns(kT0 + i * kStep, {r * std::sin(w * t), r * (1 - std::cos(w * t)), 0}, w * t));
    }
    return out;
  };
  const RpeResult r = evaluate_rpe(circle(0.5), moved(circle(0.52), some_rigid_transform()));
  ASSERT_EQ(r.pairs.size(), 40u);
  EXPECT_NEAR(r.trans_m.rmse, 0.02 * 4.0 * std::sin(0.25), 1e-12);
  EXPECT_NEAR(r.trans_m.min, 0.02 * 4.0 * std::sin(0.25), 1e-12);
  EXPECT_NEAR(r.rot_deg.max, 0.0, 1e-9);
}

TEST(RpeTest, ConstantYawRateErrorGivesKnownRotationalError) {
  // Turning in place: the ground truth at 0.2 rad/s, the estimate at 0.21 rad/s. Over 1 s the
  // error rotation is Rz(0.21) Rz(-0.2) = Rz(0.01): 0.01 rad = 0.572957795 deg on every pair.
  std::vector<api::StampedPose> gt;
  std::vector<api::StampedPose> est;
  for (int i = 0; i <= 50; ++i) {
    gt.push_back(pose_ns(kT0 + i * kStep, {0, 0, 0}, 0.2 * 0.1 * i));
    est.push_back(pose_ns(kT0 + i * kStep, {0, 0, 0}, 0.21 * 0.1 * i));
  }
  const RpeResult r = evaluate_rpe(gt, est);
  ASSERT_EQ(r.pairs.size(), 40u);
  EXPECT_NEAR(r.rot_deg.rmse, 0.01 * kRadToDeg, 1e-10);
  EXPECT_NEAR(r.rot_deg.mean, 0.01 * kRadToDeg, 1e-10);
  EXPECT_NEAR(r.rot_deg.median, 0.01 * kRadToDeg, 1e-10);
  EXPECT_NEAR(r.pairs[7].rot_error_rad, 0.01, 1e-12);
  EXPECT_NEAR(r.trans_m.max, 0.0, 1e-15);
}

TEST(RpeTest, ScaleOptionScalesTheEstimatedMotion) {
  // A half-size estimate: 0.25 m short over each second at scale 1, exact at scale 2.
  const auto gt = straight(0.5);
  const auto half = straight(0.25);
  EXPECT_NEAR(evaluate_rpe(gt, half).trans_m.rmse, 0.25, 1e-12);
  RpeOptions o;
  o.scale = 2.0;
  EXPECT_NEAR(evaluate_rpe(gt, half, o).trans_m.rmse, 0.0, 1e-12);
}

TEST(RpeTest, DeltaOptionSetsThePairSpacing) {
  // delta 2 s: j = i + 20 for i = 0..29 (i = 30 reaches the last pose): 30 pairs, 2 x 0.02 m.
  RpeOptions o;
  o.delta_s = 2.0;
  const RpeResult r = evaluate_rpe(straight(0.5), straight(0.52), o);
  ASSERT_EQ(r.pairs.size(), 30u);
  EXPECT_EQ(r.pairs[0].est_second, 20u);
  EXPECT_NEAR(r.trans_m.rmse, 0.04, 1e-12);
}

TEST(RpeTest, OffsetShiftsTheGroundTruthLookup) {
  // An accelerating motion x = t^2 (so a wrong time lookup shows), the estimate's clock 0.3 s
  // behind: only with --offset 0.3 does each estimate pose meet its own ground truth.
  auto accelerating = [](std::int64_t shift_ns) {
    std::vector<api::StampedPose> out;
    for (int i = 0; i <= 50; ++i) {
      const double t = 0.1 * i;
      out.push_back(pose_ns(kT0 + i * kStep + shift_ns, {t * t, 0, 0}));
    }
    return out;
  };
  const auto gt = accelerating(0);
  const auto est = accelerating(-300'000'000);
  RpeOptions o;
  o.offset_s = 0.3;
  const RpeResult r = evaluate_rpe(gt, est, o);
  ASSERT_EQ(r.pairs.size(), 40u);
  EXPECT_EQ(r.pairs[0].gt_first, 0u);
  EXPECT_NEAR(r.trans_m.max, 0.0, 1e-12);
  // Without it, the pair of estimate poses at true times t, t + 1 (motion 2t + 1) meets the
  // ground truth of t - 0.3, t + 0.7 (motion 2t + 0.4): 0.6 m apart (the median, since the first
  // pairs meet the clamped start of the ground truth instead).
  const RpeResult wrong = evaluate_rpe(gt, est);
  EXPECT_NEAR(wrong.trans_m.median, 0.6, 1e-9);
}

TEST(RpeTest, PairsWithoutGroundTruthNearbyAreSkipped) {
  // Ground truth 0..5 s at 10 Hz without 2.1..2.9 s: median interval 0.1 s, so ground truth must
  // lie within 0.2 s. Estimate poses at 2.3..2.7 s have none (2.2 and 2.8 are exactly 0.2 s away,
  // which the script's strict '>' keeps). Of the 40 pairs, those with i in 23..27 or j = i + 10
  // in 23..27 (i in 13..17) go: 30 remain.
  auto gt = straight(0.5);
  gt.erase(gt.begin() + 21, gt.begin() + 30);
  const RpeResult r = evaluate_rpe(gt, straight(0.5));
  EXPECT_EQ(r.pairs.size(), 30u);
  EXPECT_EQ(r.skipped_without_gt, 10u);
  for (const RpePair& p : r.pairs) {
    EXPECT_FALSE(p.est_first >= 23 && p.est_first <= 27) << p.est_first;
    EXPECT_FALSE(p.est_second >= 23 && p.est_second <= 27) << p.est_second;
  }
}

TEST(RpeTest, EstimateShorterThanDeltaIsAnErrorWithTheReason) {
  const auto gt = straight(0.5);
  const std::vector<api::StampedPose> short_est(gt.begin(), gt.begin() + 8);  // 0.7 s
  try {
    evaluate_rpe(gt, short_est);
    FAIL() << "expected EvalError";
  } catch (const EvalError& e) {
    EXPECT_NE(std::string(e.what()).find("spans 0.7 s, less than the RPE delta of 1 s"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(evaluate_rpe(gt, std::vector<api::StampedPose>(gt.begin(), gt.begin() + 1)),
               EvalError);
}

TEST(RpeTest, ADeltaBelowTheSamplingIntervalIsAnErrorNotAZero) {
  // At 10 Hz the pose nearest to t_i + 0.01 s is pose i itself. The script would compare each
  // pose with itself and report 0; here no pair is formed and the reason says why.
  RpeOptions o;
  o.delta_s = 0.01;
  try {
    evaluate_rpe(straight(0.5), straight(0.6), o);
    FAIL() << "expected EvalError";
  } catch (const EvalError& e) {
    EXPECT_NE(std::string(e.what()).find("the pose itself"), std::string::npos) << e.what();
  }
}

TEST(RpeTest, UnsortedTrajectoriesAreRejected) {
  const auto gt = straight(0.5);
  auto swapped = gt;
  std::swap(swapped[3], swapped[4]);
  EXPECT_THROW(evaluate_rpe(gt, swapped), EvalError);
  EXPECT_THROW(evaluate_rpe(swapped, gt), EvalError);
}

// evaluate_rpe.py's evaluate_trajectory with --fixed_delta, transcribed with 4x4 matrices (and
// the documented i == j skip), as an independent check of the frame conventions.
struct ScriptPair {
  std::size_t i, j;
  double trans, rot;
};
std::vector<ScriptPair> evaluate_rpe_py(const std::vector<api::StampedPose>& gt,
                                        const std::vector<api::StampedPose>& est, double delta,
                                        double offset, double scale) {
  auto mat = [](const api::StampedPose& p) {
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    T.topLeftCorner<3, 3>() =
        Eigen::Quaterniond(p.q_xyzw[3], p.q_xyzw[0], p.q_xyzw[1], p.q_xyzw[2]).toRotationMatrix();
    T.topRightCorner<3, 1>() = p.p;
    return T;
  };
  auto ominus = [](const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
    return Eigen::Matrix4d(a.inverse() * b);
  };
  const auto sg = stamps_of(gt);
  const auto se = stamps_of(est);
  std::vector<std::int64_t> intervals;
  for (std::size_t k = 1; k < sg.size(); ++k) intervals.push_back(sg[k].ns() - sg[k - 1].ns());
  std::sort(intervals.begin(), intervals.end());
  const std::size_t m = intervals.size() / 2;
  const double gt_max =
      (intervals.size() % 2 ? 2.0 * intervals[m] : double(intervals[m - 1] + intervals[m])) * 1e-9;
  std::vector<ScriptPair> out;
  for (std::size_t i = 0; i < est.size(); ++i) {
    const std::size_t j = closest_index(se, est[i].t + delta);
    if (j == est.size() - 1 || j == i) continue;
    const std::size_t g0 = closest_index(sg, est[i].t + offset);
    const std::size_t g1 = closest_index(sg, est[j].t + offset);
    if (std::abs(seconds_between(sg[g0], est[i].t + offset)) > gt_max + 1e-12 ||
        std::abs(seconds_between(sg[g1], est[j].t + offset)) > gt_max + 1e-12) {
      continue;
    }
    Eigen::Matrix4d rel_est = ominus(mat(est[j]), mat(est[i]));
    rel_est.topRightCorner<3, 1>() *= scale;
    const Eigen::Matrix4d error44 = ominus(rel_est, ominus(mat(gt[g1]), mat(gt[g0])));
    out.push_back(
        {i, j, error44.topRightCorner<3, 1>().norm(),
         std::acos(std::clamp((error44.topLeftCorner<3, 3>().trace() - 1) / 2, -1.0, 1.0))});
  }
  return out;
}

TEST(RpeTest, MatchesATranscriptionOfEvaluateRpePyOnIrregularData) {
  std::mt19937 rng(11);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_int_distribution<std::int64_t> jitter(-3'000'000, 3'000'000);
  // Ground truth at ~100 Hz, a random smooth motion.
  std::vector<api::StampedPose> gt;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Vector3d v(0.3, 0.1, 0.0);
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  for (std::int64_t k = 0; k < 1500; ++k) {
    v += 0.02 * Eigen::Vector3d(n01(rng), n01(rng), 0.3 * n01(rng));
    p += 0.01 * v;
    q = (q * Eigen::Quaterniond(
                 Eigen::AngleAxisd(0.01, Eigen::Vector3d(n01(rng), n01(rng), 2.0).normalized())))
            .normalized();
    gt.push_back(pose_ns(kT0 + k * 10'000'000 + jitter(rng) / 10, p));
    gt.back().q_xyzw = Eigen::Vector4d(q.x(), q.y(), q.z(), q.w());
  }
  // Estimate at ~30 Hz: ground truth with noise, 40 ms late, at scale 0.8, in another frame.
  std::vector<api::StampedPose> est;
  for (std::size_t k = 0; k < gt.size(); k += 3) {
    api::StampedPose e = gt[k];
    e.t = api::Time::from_ns(e.t.ns() - 40'000'000 + jitter(rng));
    e.p = 0.8 * e.p + 0.005 * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    const Eigen::Quaterniond dq(Eigen::AngleAxisd(0.01 * n01(rng), Eigen::Vector3d::UnitY()));
    const Eigen::Quaterniond qe =
        Eigen::Quaterniond(e.q_xyzw[3], e.q_xyzw[0], e.q_xyzw[1], e.q_xyzw[2]) * dq;
    e.q_xyzw = Eigen::Vector4d(qe.x(), qe.y(), qe.z(), qe.w());
    est.push_back(e);
  }
  est = moved(est, some_rigid_transform());

  RpeOptions o;
  o.delta_s = 0.5;
  o.offset_s = 0.04;
  o.scale = 1.25;
  const RpeResult r = evaluate_rpe(gt, est, o);
  const auto expected = evaluate_rpe_py(gt, est, 0.5, 0.04, 1.25);
  ASSERT_EQ(r.pairs.size(), expected.size());
  ASSERT_GT(r.pairs.size(), 400u);
  for (std::size_t k = 0; k < expected.size(); ++k) {
    EXPECT_EQ(r.pairs[k].est_first, expected[k].i);
    EXPECT_EQ(r.pairs[k].est_second, expected[k].j);
    EXPECT_NEAR(r.pairs[k].trans_error_m, expected[k].trans, 1e-10);
    EXPECT_NEAR(r.pairs[k].rot_error_rad, expected[k].rot, 1e-7);  // arccos loses digits
  }
}

}  // namespace
}  // namespace slam::eval
