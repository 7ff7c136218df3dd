#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "eval_test_util.hpp"
#include "slam/eval/evaluation.hpp"

namespace slam::eval {
namespace {

using testing::helix;
using testing::moved;
using testing::some_rigid_transform;

Evaluation noisy_helix_evaluation() {
  const auto gt = helix(400);
  auto est = gt;
  for (std::size_t i = 0; i < est.size(); ++i) est[i].p.x() += (i % 3 == 0 ? 0.01 : -0.004);
  EvaluationOptions o;
  o.ate.align = AlignmentKind::kSim3;
  return evaluate(gt, moved(est, some_rigid_transform()), o);
}

TEST(EvalReportTest, JsonHasTheContractKeysWithExactValues) {
  const Evaluation ev = noisy_helix_evaluation();
  ASSERT_TRUE(ev.rpe.has_value());
  const auto j = nlohmann::json::parse(format_json(ev, {"gt.txt", "est.txt"}));
  for (const char* k : {"rmse", "mean", "median", "std", "min", "max"}) {
    ASSERT_TRUE(j["ate"].contains(k)) << k;
  }
  // Printed to round-trip: the parsed doubles equal the computed ones bit for bit.
  EXPECT_EQ(j["ate"]["rmse"].get<double>(), ev.ate.error_m.rmse);
  EXPECT_EQ(j["ate"]["std"].get<double>(), ev.ate.error_m.stddev);
  EXPECT_EQ(j["pairs"].get<std::size_t>(), ev.ate.pairs.size());
  EXPECT_EQ(j["gt_poses"].get<std::size_t>(), 400u);
  EXPECT_EQ(j["est_poses"].get<std::size_t>(), 400u);
  for (const char* k :
       {"delta_s", "pairs", "trans_rmse", "trans_mean", "trans_median", "trans_std", "trans_min",
        "trans_max", "rot_rmse_deg", "rot_mean_deg", "rot_median_deg"}) {
    ASSERT_TRUE(j["rpe"].contains(k)) << k;
  }
  EXPECT_EQ(j["rpe"]["trans_rmse"].get<double>(), ev.rpe->trans_m.rmse);
  EXPECT_EQ(j["rpe"]["rot_rmse_deg"].get<double>(), ev.rpe->rot_deg.rmse);
  EXPECT_EQ(j["rpe"]["pairs"].get<std::size_t>(), ev.rpe->pairs.size());
  EXPECT_EQ(j["rpe"]["delta_s"].get<double>(), 1.0);
  EXPECT_EQ(j["alignment"]["kind"], "sim3");
  EXPECT_EQ(j["alignment"]["scale"].get<double>(), ev.ate.T_gt_est.scale);
  EXPECT_EQ(j["alignment"]["rotation_xyzw"].size(), 4u);
  EXPECT_EQ(j["alignment"]["translation_m"].size(), 3u);
  EXPECT_EQ(j["files"]["estimate"], "est.txt");
  EXPECT_FALSE(j.contains("rpe_unavailable_reason"));
}

TEST(EvalReportTest, UnavailableRpeIsNullWithAReason) {
  const auto gt = helix(300);
  const std::vector<api::StampedPose> est(gt.begin(), gt.begin() + 20);  // 0.63 s < 1 s
  const Evaluation ev = evaluate(gt, est);
  EXPECT_FALSE(ev.rpe.has_value());
  EXPECT_NE(ev.rpe_unavailable.find("less than the RPE delta"), std::string::npos);
  const auto j = nlohmann::json::parse(format_json(ev));
  EXPECT_TRUE(j["rpe"].is_null());
  EXPECT_EQ(j["rpe_unavailable_reason"].get<std::string>(), ev.rpe_unavailable);
  EXPECT_NE(format_summary(ev).find("RPE (1 s) unavailable: "), std::string::npos);
}

TEST(EvalReportTest, SummaryNamesPairsAteAndRpe) {
  const Evaluation ev = noisy_helix_evaluation();
  const std::string s = format_summary(ev, {"gt.txt", "est.txt"});
  EXPECT_NE(s.find("estimate est.txt against ground truth gt.txt\n"), std::string::npos) << s;
  EXPECT_NE(s.find("pairs 400 (of 400 estimate poses, 400 ground-truth)\n"), std::string::npos)
      << s;
  EXPECT_NE(s.find("alignment sim3: rotation "), std::string::npos) << s;
  EXPECT_NE(s.find("ATE rmse "), std::string::npos) << s;
  EXPECT_NE(s.find("RPE (1 s, " + std::to_string(ev.rpe->pairs.size()) + " pairs) trans rmse "),
            std::string::npos)
      << s;
  EXPECT_NE(s.find("rot   rmse "), std::string::npos) << s;
}

TEST(EvalReportTest, SummaryShowsATinyAteInsteadOfRoundingItToZero) {
  const auto gt = helix(100);
  auto est = gt;
  est[10].p.x() += 3e-8;
  const std::string s = format_summary(evaluate(gt, est));
  EXPECT_EQ(s.find("ATE rmse 0.000000 m"), std::string::npos) << s;
  EXPECT_NE(s.find("e-09 m"), std::string::npos) << s;
}

}  // namespace
}  // namespace slam::eval
