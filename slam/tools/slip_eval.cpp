// slip_eval: slip detection against the truth, and the slip plot (the paper's Fig. 8).
//
//   slip_eval score TRUE_SLIP.txt DETECTED_SLIP.txt [--json] [--tolerance S] [--max-latency S]
//   slip_eval plot ESTIMATES.csv --out FILE.svg [--truth SLIP.txt] [--detected SLIP.txt]
//                  [--threshold RADPS] [--title TEXT]
//
// score: which true intervals a detector found, the detection latency (detected start - true
// start) and the false detections (slam::eval::score_slip). plot: the yaw-rate difference and
// phi_k of slam_run --estimates-out over time, true slips shaded, detections as bars.
// Exit codes: 0 ok, 1 bad input, 2 usage error.

#include <cstdio>
#include <exception>
#include <filesystem>
#include <string>
#include <vector>

#include "slam/eval/error.hpp"
#include "slam/eval/plot.hpp"
#include "slam/eval/slip.hpp"
#include "slam/io/sensor_files.hpp"
#include <stdexcept>

namespace {

constexpr const char* kUsage =
    "usage: slip_eval score TRUE_SLIP.txt DETECTED_SLIP.txt [--json] [--tolerance S] [--max-latency S]\n"
    "       slip_eval plot ESTIMATES.csv --out FILE.svg [--truth SLIP.txt] [--detected SLIP.txt]\n"
    "                      [--threshold RADPS] [--title TEXT]\n"
    "\n"
    "score: per true slip interval detected or not and the latency (detected start - true start);\n"
    "       detections matching no true interval are false. A detection matches when it overlaps\n"
    "       the true interval widened by --tolerance on both sides (default 0.5 s); on time when\n"
    "       the latency is <= --max-latency (default 0.3 s).\n"
    "plot:  the encoder-gyro yaw-rate difference and the slip factor phi_k over time from a\n"
    "       slam_run --estimates-out CSV, the true slips shaded, the detected ones as bars.\n";

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

double number(const std::string& flag, const std::string& text) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size()) throw UsageError(flag + ": not a number: '" + text + "'");
  return v;
}

int score(const std::vector<std::string>& args) {
  std::vector<std::string> files;
  bool json = false;
  slam::eval::SlipScoreOptions options;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= args.size()) throw UsageError(a + " needs a value");
      return args[++i];
    };
    if (a == "--json") json = true;
    else if (a == "--tolerance") options.match_tolerance_s = number(a, value());
    else if (a == "--max-latency") options.max_latency_s = number(a, value());
    else if (!a.empty() && a[0] == '-') throw UsageError("unknown option '" + a + "'");
    else files.push_back(a);
  }
  if (files.size() != 2) throw UsageError("score needs TRUE_SLIP.txt and DETECTED_SLIP.txt");
  const auto truth = slam::io::read_slip_intervals(files[0]);
  const auto detected = slam::io::read_slip_intervals(files[1]);
  const slam::eval::SlipScore s = slam::eval::score_slip(truth, detected, options);
  if (json) {
    std::fputs(slam::eval::format_slip_json(s).c_str(), stdout);
    return 0;
  }
  std::printf("true intervals %zu, detected %zu (on time %zu, latency <= %.3g s), false detections %zu "
              "(of %zu detected intervals)\n",
              s.truth.size(), s.detected, s.on_time, options.max_latency_s, s.false_detections.size(),
              s.detected_intervals);
  for (const auto& t : s.truth) {
    std::printf("  %s-%s %-5s  ", t.truth.t_start.to_string().c_str(), t.truth.t_end.to_string().c_str(),
                slam::io::to_string(t.truth.wheel).c_str());
    if (t.detected) {
      std::printf("detected, latency %+.3f s%s, wheel %s\n", *t.latency_s, t.on_time ? "" : " (late)",
                  slam::io::to_string(*t.detected_wheel).c_str());
    } else {
      std::printf("missed\n");
    }
  }
  for (const auto& f : s.false_detections) {
    std::printf("  false: %s-%s %s\n", f.t_start.to_string().c_str(), f.t_end.to_string().c_str(),
                slam::io::to_string(f.wheel).c_str());
  }
  return 0;
}

int plot(const std::vector<std::string>& args) {
  std::vector<std::string> files;
  std::string out, truth_path, detected_path;
  slam::eval::SlipPlotOptions options;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= args.size()) throw UsageError(a + " needs a value");
      return args[++i];
    };
    if (a == "--out") out = value();
    else if (a == "--truth") truth_path = value();
    else if (a == "--detected") detected_path = value();
    else if (a == "--threshold") options.threshold_radps = number(a, value());
    else if (a == "--title") options.title = value();
    else if (!a.empty() && a[0] == '-') throw UsageError("unknown option '" + a + "'");
    else files.push_back(a);
  }
  if (files.size() != 1) throw UsageError("plot needs one ESTIMATES.csv");
  if (out.empty()) throw UsageError("plot needs --out FILE.svg");
  const auto rows = slam::eval::read_estimates_csv(files[0]);
  std::vector<api::SlipInterval> truth, detected;
  if (!truth_path.empty()) truth = slam::io::read_slip_intervals(truth_path);
  if (!detected_path.empty()) detected = slam::io::read_slip_intervals(detected_path);
  if (options.title.empty()) options.title = "slip detection: " + std::filesystem::path(files[0]).filename().string();
  slam::eval::write_slip_svg(out, rows, truth, detected, options);
  std::printf("slip plot of %zu estimates, %zu true and %zu detected intervals written to %s\n", rows.size(),
              truth.size(), detected.size(), out.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> all(argv + 1, argv + argc);
  try {
    if (all.empty()) throw UsageError("no command given (score or plot)");
    const std::string& cmd = all[0];
    if (cmd == "-h" || cmd == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    const std::vector<std::string> rest(all.begin() + 1, all.end());
    if (cmd == "score") return score(rest);
    if (cmd == "plot") return plot(rest);
    throw UsageError("unknown command '" + cmd + "' (score or plot)");
  } catch (const UsageError& e) {
    std::fprintf(stderr, "slip_eval: %s\n%s", e.what(), kUsage);
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "slip_eval: %s\n", e.what());
    return 1;
  }
}
