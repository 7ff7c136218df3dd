#include "slam/eval/slip.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string_view>

#include "internal.hpp"
#include "slam/eval/error.hpp"
#include "slam/io/sensor_files.hpp"

namespace slam::eval {
namespace {

void check_interval(const api::SlipInterval& s, const char* which) {
  if (s.t_end < s.t_start) {
    throw EvalError(std::string(which) + " slip interval [" + s.t_start.to_string() + ", " + s.t_end.to_string() +
                    "] ends before it starts");
  }
}

std::vector<api::SlipInterval> sorted(std::span<const api::SlipInterval> in) {
  std::vector<api::SlipInterval> out(in.begin(), in.end());
  std::stable_sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.t_start < b.t_start; });
  return out;
}

}  // namespace

SlipScore score_slip(std::span<const api::SlipInterval> truth, std::span<const api::SlipInterval> detected,
                     const SlipScoreOptions& options) {
  if (!std::isfinite(options.match_tolerance_s) || options.match_tolerance_s < 0.0 ||
      options.match_tolerance_s > internal::kMaxDurationS) {
    throw EvalError("match_tolerance_s must be >= 0 and at most 1e6 s, got " +
                    internal::number_text(options.match_tolerance_s));
  }
  if (!std::isfinite(options.max_latency_s) || options.max_latency_s < 0.0) {
    throw EvalError("max_latency_s must be >= 0, got " + internal::number_text(options.max_latency_s));
  }
  for (const auto& s : truth) check_interval(s, "true");
  for (const auto& s : detected) check_interval(s, "detected");
  const std::int64_t tol_ns = std::llround(options.match_tolerance_s * 1e9);

  SlipScore score;
  score.options = options;
  score.detected_intervals = detected.size();
  const std::vector<api::SlipInterval> t_sorted = sorted(truth);
  const std::vector<api::SlipInterval> d_sorted = sorted(detected);
  std::vector<bool> matched(d_sorted.size(), false);
  double latency_sum = 0.0;
  for (const auto& t : t_sorted) {
    TrueSlipScore ts;
    ts.truth = t;
    const std::int64_t lo = t.t_start.ns() - tol_ns;
    const std::int64_t hi = t.t_end.ns() + tol_ns;
    for (std::size_t i = 0; i < d_sorted.size(); ++i) {
      const auto& d = d_sorted[i];
      if (d.t_start.ns() > hi || d.t_end.ns() < lo) continue;
      matched[i] = true;
      if (!ts.detected) {  // d_sorted is by start: the first match is the earliest
        ts.detected = true;
        ts.latency_s = api::seconds_between(d.t_start, t.t_start);
        ts.detected_wheel = d.wheel;
      }
    }
    if (ts.detected) {
      ++score.detected;
      ts.on_time = *ts.latency_s <= options.max_latency_s;
      if (ts.on_time) ++score.on_time;
      latency_sum += *ts.latency_s;
      score.max_latency_s = std::max(score.max_latency_s.value_or(*ts.latency_s), *ts.latency_s);
    }
    score.truth.push_back(ts);
  }
  if (score.detected > 0) score.mean_latency_s = latency_sum / static_cast<double>(score.detected);
  for (std::size_t i = 0; i < d_sorted.size(); ++i) {
    if (!matched[i]) score.false_detections.push_back(d_sorted[i]);
  }
  return score;
}

std::string format_slip_json(const SlipScore& score) {
  using nlohmann::json;
  const auto opt = [](const std::optional<double>& v) { return v ? json(*v) : json(nullptr); };
  json intervals = json::array();
  for (const auto& t : score.truth) {
    intervals.push_back({{"t_start", t.truth.t_start.seconds()},
                         {"t_end", t.truth.t_end.seconds()},
                         {"wheel", io::to_string(t.truth.wheel)},
                         {"detected", t.detected},
                         {"latency_s", opt(t.latency_s)},
                         {"on_time", t.on_time},
                         {"detected_wheel", t.detected_wheel ? json(io::to_string(*t.detected_wheel)) : json(nullptr)}});
  }
  json falses = json::array();
  for (const auto& f : score.false_detections) {
    falses.push_back(
        {{"t_start", f.t_start.seconds()}, {"t_end", f.t_end.seconds()}, {"wheel", io::to_string(f.wheel)}});
  }
  json j = {{"options",
             {{"match_tolerance_s", score.options.match_tolerance_s}, {"max_latency_s", score.options.max_latency_s}}},
            {"true_intervals", score.truth.size()},
            {"detected_intervals", score.detected_intervals},
            {"detected", score.detected},
            {"on_time", score.on_time},
            {"false_detections", score.false_detections.size()},
            {"mean_latency_s", opt(score.mean_latency_s)},
            {"max_latency_s", opt(score.max_latency_s)},
            {"intervals", intervals},
            {"false", falses}};
  return j.dump(2) + "\n";
}

namespace {

std::vector<std::string_view> split_csv(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    std::string_view f = line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
    while (!f.empty() && (f.front() == ' ' || f.front() == '\t')) f.remove_prefix(1);
    while (!f.empty() && (f.back() == ' ' || f.back() == '\t' || f.back() == '\r')) f.remove_suffix(1);
    out.push_back(f);
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return out;
}

}  // namespace

std::vector<EstimateRow> read_estimates_csv(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw EvalError(path.string() + ": cannot open file");
  std::string line;
  std::size_t line_no = 0;
  std::vector<std::string> header;
  int col_t = -1, col_phi = -1, col_diff = -1, col_slipping = -1, col_state = -1;
  std::vector<EstimateRow> rows;
  const auto where = [&] { return path.string() + ":" + std::to_string(line_no) + ": "; };
  while (std::getline(in, line)) {
    ++line_no;
    std::string_view v = line;
    if (line_no == 1 && v.starts_with("\xEF\xBB\xBF")) v.remove_prefix(3);
    while (!v.empty() && (v.back() == '\r' || v.back() == ' ')) v.remove_suffix(1);
    if (v.empty() || v.front() == '#') continue;
    const auto fields = split_csv(v);
    if (header.empty()) {
      for (std::size_t i = 0; i < fields.size(); ++i) {
        header.emplace_back(fields[i]);
        const auto c = static_cast<int>(i);
        if (fields[i] == "t") col_t = c;
        else if (fields[i] == "slip_factor") col_phi = c;
        else if (fields[i] == "yaw_rate_diff_radps") col_diff = c;
        else if (fields[i] == "slipping") col_slipping = c;
        else if (fields[i] == "state") col_state = c;
      }
      if (col_t < 0 || col_phi < 0 || col_diff < 0) {
        throw EvalError(where() + "the header must name the columns t, slip_factor and yaw_rate_diff_radps");
      }
      continue;
    }
    if (fields.size() != header.size()) {
      throw EvalError(where() + std::to_string(fields.size()) + " fields, the header names " +
                      std::to_string(header.size()));
    }
    const auto number = [&](int col) {
      const std::string_view f = fields[static_cast<std::size_t>(col)];
      double x = 0.0;
      const auto [ptr, ec] = std::from_chars(f.data(), f.data() + f.size(), x);
      if (f.empty() || ec != std::errc() || ptr != f.data() + f.size()) {
        throw EvalError(where() + header[static_cast<std::size_t>(col)] + ": not a number: '" + std::string(f) + "'");
      }
      return x;
    };
    EstimateRow r;
    try {
      r.t = api::Time::parse_seconds(fields[static_cast<std::size_t>(col_t)]);
    } catch (const std::exception& e) {
      throw EvalError(where() + "t: " + e.what());
    }
    r.slip_factor = number(col_phi);
    r.yaw_rate_diff_radps = number(col_diff);
    if (col_slipping >= 0) r.slipping = number(col_slipping) != 0.0;
    if (col_state >= 0) r.state = std::string(fields[static_cast<std::size_t>(col_state)]);
    rows.push_back(std::move(r));
  }
  if (header.empty()) throw EvalError(path.string() + ": empty file (no header line)");
  return rows;
}

}  // namespace slam::eval
