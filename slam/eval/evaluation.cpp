#include "slam/eval/evaluation.hpp"

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <numbers>

#include "slam/eval/error.hpp"

namespace slam::eval {
namespace {

/// Fixed decimals, or scientific when a non-zero value would print as zero.
std::string number(double v, int decimals) {
  char buf[48];
  const double smallest = 0.5 * std::pow(10.0, -decimals);
  if (v != 0.0 && std::abs(v) < smallest) {
    std::snprintf(buf, sizeof buf, "%.2e", v);
  } else {
    std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  }
  return buf;
}

/// Fixed decimals, without a "-0.0000".
std::string fixed(double v, int decimals) {
  char buf[48];
  if (std::abs(v) < 0.5 * std::pow(10.0, -decimals)) v = 0.0;
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

std::string stats_line(const ErrorStats& s, const char* unit, int decimals, bool all) {
  std::string out = "rmse " + number(s.rmse, decimals) + " " + unit + "  mean " +
                    number(s.mean, decimals) + "  median " + number(s.median, decimals);
  if (all) {
    out += "  std " + number(s.stddev, decimals) + "  min " + number(s.min, decimals) + "  max " +
           number(s.max, decimals);
  }
  return out;
}

}  // namespace

Evaluation evaluate(std::span<const api::StampedPose> gt, std::span<const api::StampedPose> est,
                    const EvaluationOptions& options) {
  Evaluation out;
  out.options = options;
  out.gt_poses = gt.size();
  out.est_poses = est.size();
  out.ate = evaluate_ate(gt, est, options.ate);
  try {
    out.rpe = evaluate_rpe(gt, est, options.rpe);
  } catch (const EvalError& e) {
    out.rpe.reset();
    out.rpe_unavailable = e.what();
  }
  return out;
}

std::string format_summary(const Evaluation& ev, const ReportLabels& labels) {
  const AteResult& ate = ev.ate;
  std::string out;
  if (!labels.estimate.empty() || !labels.groundtruth.empty()) {
    out += "estimate " + labels.estimate + " against ground truth " + labels.groundtruth + "\n";
  }
  out += "pairs " + std::to_string(ate.pairs.size()) + " (of " + std::to_string(ev.est_poses) +
         " estimate poses, " + std::to_string(ev.gt_poses) + " ground-truth)\n";

  out += "alignment " + std::string(to_string(ate.options.align));
  if (ate.options.align == AlignmentKind::kNone) {
    out += " (estimate taken in the ground-truth frame)";
  } else {
    const Eigen::AngleAxisd aa(ate.T_gt_est.rotation.quaternion());
    const Eigen::Vector3d& t = ate.T_gt_est.translation;
    out += ": rotation " + fixed(aa.angle() * 180.0 / std::numbers::pi, 3) + " deg, translation (" +
           fixed(t.x(), 4) + ", " + fixed(t.y(), 4) + ", " + fixed(t.z(), 4) + ") m";
    if (ate.options.align == AlignmentKind::kSim3) {
      out += ", scale " + fixed(ate.T_gt_est.scale, 6);
    }
  }
  if (ate.options.scale != 1.0) out += "; estimate scaled by " + fixed(ate.options.scale, 6);
  out += "\n";

  out += "ATE " + stats_line(ate.error_m, "m", 6, true) + "\n";

  char delta[32];
  std::snprintf(delta, sizeof delta, "%g s", ev.options.rpe.delta_s);
  if (ev.rpe) {
    const std::string head =
        "RPE (" + std::string(delta) + ", " + std::to_string(ev.rpe->pairs.size()) + " pairs) ";
    out += head + "trans " + stats_line(ev.rpe->trans_m, "m", 6, true) + "\n";
    out += std::string(head.size(), ' ') + "rot   " + stats_line(ev.rpe->rot_deg, "deg", 4, true) +
           "\n";
  } else {
    out += "RPE (" + std::string(delta) + ") unavailable: " + ev.rpe_unavailable + "\n";
  }
  return out;
}

std::string format_json(const Evaluation& ev, const ReportLabels& labels) {
  using Json = nlohmann::ordered_json;
  const AteResult& ate = ev.ate;
  auto stats = [](const ErrorStats& s) {
    return Json{{"rmse", s.rmse},  {"mean", s.mean}, {"median", s.median},
                {"std", s.stddev}, {"min", s.min},   {"max", s.max}};
  };
  Json j;
  j["files"] = {{"groundtruth", labels.groundtruth}, {"estimate", labels.estimate}};
  j["gt_poses"] = ev.gt_poses;
  j["est_poses"] = ev.est_poses;
  j["pairs"] = ate.pairs.size();
  j["ate"] = stats(ate.error_m);
  if (ev.rpe) {
    const RpeResult& r = *ev.rpe;
    j["rpe"] = {{"delta_s", r.options.delta_s},
                {"pairs", r.pairs.size()},
                {"trans_rmse", r.trans_m.rmse},
                {"trans_mean", r.trans_m.mean},
                {"trans_median", r.trans_m.median},
                {"trans_std", r.trans_m.stddev},
                {"trans_min", r.trans_m.min},
                {"trans_max", r.trans_m.max},
                {"rot_rmse_deg", r.rot_deg.rmse},
                {"rot_mean_deg", r.rot_deg.mean},
                {"rot_median_deg", r.rot_deg.median},
                {"rot_std_deg", r.rot_deg.stddev},
                {"rot_min_deg", r.rot_deg.min},
                {"rot_max_deg", r.rot_deg.max},
                {"gt_max_time_difference_s", r.gt_max_time_difference_s},
                {"skipped_without_gt", r.skipped_without_gt},
                {"skipped_self_pairs", r.skipped_self_pairs}};
  } else {
    j["rpe"] = nullptr;
    j["rpe_unavailable_reason"] = ev.rpe_unavailable;
  }
  const Eigen::Quaterniond& q = ate.T_gt_est.rotation.quaternion();
  const Eigen::Vector3d& t = ate.T_gt_est.translation;
  j["alignment"] = {{"kind", std::string(to_string(ate.options.align))},
                    {"scale", ate.T_gt_est.scale},
                    {"rotation_xyzw", {q.x(), q.y(), q.z(), q.w()}},
                    {"translation_m", {t.x(), t.y(), t.z()}}};
  j["options"] = {{"max_difference_s", ate.options.max_difference_s},
                  {"offset_s", ate.options.offset_s},
                  {"scale", ate.options.scale},
                  {"rpe_delta_s", ev.options.rpe.delta_s}};
  return j.dump(2) + "\n";
}

}  // namespace slam::eval
