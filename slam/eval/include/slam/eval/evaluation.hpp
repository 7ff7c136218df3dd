#pragma once
/// @file
/// The whole evaluation the slam_eval tool prints: ATE, RPE when it can be computed, and the
/// human-readable and JSON reports of it.

#include <cstddef>
#include <optional>
#include <span>
#include <string>

#include "api/samples.hpp"
#include "slam/eval/ate.hpp"
#include "slam/eval/rpe.hpp"

namespace slam::eval {

/// Options of evaluate(). ATE and RPE take their offset and scale from their own structs; set
/// both alike to evaluate one estimate consistently (slam_eval does).
struct EvaluationOptions {
  AteOptions ate;
  RpeOptions rpe;
};

/// ATE and RPE of one estimate.
struct Evaluation {
  EvaluationOptions options;
  std::size_t gt_poses = 0;
  std::size_t est_poses = 0;
  AteResult ate;
  std::optional<RpeResult> rpe;  ///< empty when RPE cannot be computed; see rpe_unavailable
  std::string rpe_unavailable;   ///< why rpe is empty (empty when it is not)
};

/// ATE and RPE of `est` against `gt`. An RPE that cannot be computed (an estimate shorter than
/// delta, say) leaves `rpe` empty with the reason; an ATE that cannot be computed throws
/// EvalError, since then there is nothing to report.
Evaluation evaluate(std::span<const api::StampedPose> gt, std::span<const api::StampedPose> est,
                    const EvaluationOptions& options = {});

/// Names shown in the reports (typically the file names).
struct ReportLabels {
  std::string groundtruth;
  std::string estimate;
};

/// The human-readable summary, several lines ending in '\n':
///   pairs 798 (of 798 estimate poses, 3000 ground-truth)
///   ATE rmse 0.012345 m  mean ...  median ...  std ...  min ...  max ...
///   RPE (1 s, 700 pairs) trans rmse ... m  ...
///                        rot rmse ... deg  ...
std::string format_summary(const Evaluation& evaluation, const ReportLabels& labels = {});

/// One JSON object (pretty-printed, ending in '\n') with keys ate {rmse, mean, median, std, min,
/// max} (m), rpe {delta_s, pairs, trans_* (m), rot_*_deg} or null with rpe_unavailable_reason,
/// pairs (ATE associations), alignment {kind, scale, rotation_xyzw, translation_m}, gt_poses,
/// est_poses, options and files. Doubles are printed to round-trip exactly.
std::string format_json(const Evaluation& evaluation, const ReportLabels& labels = {});

}  // namespace slam::eval
