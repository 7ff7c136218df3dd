#include "slam/core/run_stats.hpp"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numeric>

namespace slam {

Percentiles percentiles(std::vector<double> values) {
  Percentiles p;
  p.count = values.size();
  if (values.empty()) return p;
  std::sort(values.begin(), values.end());
  const auto rank = [&](double q) {
    const auto n = static_cast<double>(values.size());
    const auto r = static_cast<std::size_t>(std::ceil(q / 100.0 * n));
    return values[std::clamp<std::size_t>(r, 1, values.size()) - 1];
  };
  p.median = rank(50.0);
  p.p90 = rank(90.0);
  p.p99 = rank(99.0);
  p.mean = std::accumulate(values.begin(), values.end(), 0.0) / static_cast<double>(values.size());
  p.max = values.back();
  return p;
}

void RunStats::add(const Estimate& e) {
  ++frames_;
  if (e.state == TrackingState::kTracking) ++tracked_;
  if (e.relocalized) ++relocalizations_;
  if (e.loop && e.loop->kind == LoopCorrection::Kind::kLoop) ++loops_accepted_;
  if (e.keyframe) ++keyframes_;
  if (e.features.manhattan) ++manhattan_frames_;
  frame_ms_.push_back(e.frame_ms);
  for (const auto& s : e.stages) stage_ms_[s.name].push_back(s.ms);
  sum_points_ += e.features.points;
  sum_lines_ += e.features.lines;
  sum_planes_ += e.features.planes;
  sum_point_matches_ += e.features.point_matches;
  sum_line_matches_ += e.features.line_matches;
  sum_plane_matches_ += e.features.plane_matches;
  for (std::uint32_t bit = 1; bit != 0; bit <<= 1) {
    if (!(e.issues & bit)) continue;
    const std::string name = issues_to_string(bit);
    if (!name.empty()) ++issues_[name];
  }
}

namespace {
nlohmann::json to_json(const Percentiles& p) {
  return {{"median", p.median}, {"p90", p.p90}, {"p99", p.p99},
          {"mean", p.mean},     {"max", p.max}, {"count", p.count}};
}
}  // namespace

std::string RunStats::to_json(const std::map<std::string, std::string>& extra_strings,
                              const std::map<std::string, double>& counters,
                              const std::map<std::string, std::map<std::string, double>>& extra_objects) const {
  nlohmann::json j;
  for (const auto& [k, v] : extra_strings) j[k] = v;
  for (const auto& [k, fields] : extra_objects) {
    nlohmann::json o = nlohmann::json::object();
    for (const auto& [name, value] : fields) o[name] = std::isfinite(value) ? nlohmann::json(value) : nlohmann::json();
    j[k] = o;
  }
  const double n = frames_ > 0 ? static_cast<double>(frames_) : 1.0;
  j["frames"] = frames_;
  j["frames_tracked"] = tracked_;
  j["tracked_fraction"] = static_cast<double>(tracked_) / n;
  j["relocalizations"] = relocalizations_;
  j["loops_accepted"] = loops_accepted_;
  j["keyframes"] = keyframes_;
  j["frame_time_ms"] = slam::to_json(frame_time_ms());
  nlohmann::json stages = nlohmann::json::object();
  for (const auto& [name, values] : stage_ms_) stages[name] = slam::to_json(percentiles(values));
  j["stage_time_ms"] = stages;
  j["features"] = {{"points", sum_points_ / n},
                   {"lines", sum_lines_ / n},
                   {"planes", sum_planes_ / n},
                   {"point_matches", sum_point_matches_ / n},
                   {"line_matches", sum_line_matches_ / n},
                   {"plane_matches", sum_plane_matches_ / n},
                   {"manhattan_frames", manhattan_frames_}};
  nlohmann::json issues = nlohmann::json::object();
  for (const auto& [name, count] : issues_) issues[name] = count;
  j["issues"] = issues;
  nlohmann::json pc = nlohmann::json::object();
  for (const auto& [name, value] : counters) pc[name] = value;
  j["pipeline_counters"] = pc;
  return j.dump(2) + "\n";
}

}  // namespace slam
