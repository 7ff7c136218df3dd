#pragma once
/// @file
/// Accumulates slam::Estimates into the summary slam_run writes as stats.json: frames, frames
/// tracked, relocalizations, per-frame time (median, p90, p99) overall and per stage, feature
/// counts, issue counts. Pipeline-agnostic.

#include <map>
#include <string>
#include <vector>

#include "slam/core/system.hpp"

namespace slam {

/// Median, p90, p99, mean and max of a sample of values.
struct Percentiles {
  double median = 0.0, p90 = 0.0, p99 = 0.0, mean = 0.0, max = 0.0;
  std::size_t count = 0;
};
/// Percentiles by the nearest-rank rule (p-th: the value at rank ceil(p/100 * n)).
Percentiles percentiles(std::vector<double> values);

class RunStats {
 public:
  void add(const Estimate& estimate);
  std::size_t frames() const { return frames_; }
  std::size_t frames_tracked() const { return tracked_; }
  std::size_t relocalizations() const { return relocalizations_; }
  /// Estimates that carried a loop correction of kind kLoop.
  std::size_t loops_accepted() const { return loops_accepted_; }
  Percentiles frame_time_ms() const { return percentiles(frame_ms_); }
  /// The summary as JSON text (keys: frames, frames_tracked, tracked_fraction, relocalizations,
  /// loops_accepted,
  /// keyframes, frame_time_ms {median, p90, p99, mean, max}, stage_time_ms {stage: {...}},
  /// features {points, lines, planes, ...: mean per frame}; extra_strings are added as top-level
  /// keys (they must not be one of those above), issues {name: count}).
  /// `counters` (System::counters()) go under "pipeline_counters"; `extra_objects` become
  /// top-level objects of numbers (a non-finite number is written as null).
  std::string to_json(const std::map<std::string, std::string>& extra_strings = {},
                      const std::map<std::string, double>& counters = {},
                      const std::map<std::string, std::map<std::string, double>>& extra_objects = {}) const;

 private:
  std::size_t frames_ = 0, tracked_ = 0, relocalizations_ = 0, keyframes_ = 0, loops_accepted_ = 0;
  std::size_t manhattan_frames_ = 0;
  std::vector<double> frame_ms_;
  std::map<std::string, std::vector<double>> stage_ms_;
  double sum_points_ = 0, sum_lines_ = 0, sum_planes_ = 0;
  double sum_point_matches_ = 0, sum_line_matches_ = 0, sum_plane_matches_ = 0;
  std::map<std::string, std::size_t> issues_;
};

}  // namespace slam
