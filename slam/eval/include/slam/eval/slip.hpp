#pragma once
/// @file
/// Slip detection against the truth: which true slip intervals (the dataset's slip.txt) a
/// detector found (its slip.txt), how late, and what it reported where there was no slip. Also
/// the reader of the per-estimate series slam_run --estimates-out writes, for the slip plot.

#include <cstddef>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "api/samples.hpp"
#include "api/time.hpp"

namespace slam::eval {

/// Options of score_slip().
struct SlipScoreOptions {
  /// A detected interval matches a true one when it overlaps the true interval widened by this
  /// much on both sides (s): a detection starting up to this long before the slip, or ending up
  /// to this long after it, still counts. (default: 0.5; must be >= 0)
  double match_tolerance_s = 0.5;
  /// A true interval counts as detected on time when its latency is at most this (s). (default:
  /// 0.3, issue 7's target; must be >= 0)
  double max_latency_s = 0.3;
};

/// One true slip interval and what the detector made of it.
struct TrueSlipScore {
  api::SlipInterval truth;
  bool detected = false;  ///< some detected interval matches it
  /// Start of the earliest matching detection minus the true start (s); negative when the
  /// detection began before the slip. Set only when detected.
  std::optional<double> latency_s;
  bool on_time = false;  ///< detected with latency_s <= max_latency_s
  /// The earliest matching detection's wheel (set when detected).
  std::optional<api::SlipInterval::Wheel> detected_wheel;
};

/// Result of score_slip().
struct SlipScore {
  SlipScoreOptions options;
  std::vector<TrueSlipScore> truth;              ///< one per true interval, sorted by start
  std::vector<api::SlipInterval> false_detections;  ///< detected intervals matching no true one
  std::size_t detected_intervals = 0;            ///< number of detected intervals given
  std::size_t detected = 0;                      ///< true intervals detected
  std::size_t on_time = 0;                       ///< true intervals detected on time
  std::optional<double> mean_latency_s;          ///< over the detected true intervals
  std::optional<double> max_latency_s;           ///< over the detected true intervals
};

/// Scores `detected` against `truth` (both in any order; wheels are reported, not matched).
/// Throws EvalError on invalid options or an interval ending before it starts.
SlipScore score_slip(std::span<const api::SlipInterval> truth, std::span<const api::SlipInterval> detected,
                     const SlipScoreOptions& options = {});

/// The score as one pretty-printed JSON object ending in '\n': options, true_intervals,
/// detected_intervals, detected, on_time, false_detections (count), mean_latency_s,
/// max_latency_s (null when nothing was detected), intervals [{t_start, t_end, wheel, detected,
/// latency_s, on_time, detected_wheel}], false [{t_start, t_end, wheel}]. Stamps in s.
std::string format_slip_json(const SlipScore& score);

/// One row of slam_run's --estimates-out CSV, as far as the slip plot needs it.
struct EstimateRow {
  api::Time t;
  double slip_factor = 1.0;          ///< phi_k
  double yaw_rate_diff_radps = 0.0;  ///< encoder minus gyro yaw rate (rad/s)
  bool slipping = false;
  std::string state;  ///< "tracking", "lost", ...
};

/// Reads an --estimates-out CSV: a header line naming the columns (at least t, slip_factor and
/// yaw_rate_diff_radps; slipping and state when present), then one row per estimate. Lines
/// starting with '#' and blank lines are skipped. Throws EvalError naming file and line on a
/// missing column or a malformed value.
std::vector<EstimateRow> read_estimates_csv(const std::filesystem::path& path);

}  // namespace slam::eval
