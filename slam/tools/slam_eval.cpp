// slam_eval: ATE and RPE of an estimated trajectory against ground truth (TUM definitions).
// Argument parsing and printing only; the evaluation is slam::eval's.
//
// Exit codes: 0 ok, 1 evaluation or input error, 2 usage error. Messages go to stderr, prefixed
// "slam_eval: ".

#include <charconv>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "slam/eval/error.hpp"
#include "slam/eval/evaluation.hpp"
#include "slam/eval/plot.hpp"
#include "slam/io/text_table.hpp"
#include "slam/io/trajectory.hpp"

namespace {

constexpr int kExitOk = 0;
constexpr int kExitEvalError = 1;
constexpr int kExitUsage = 2;

constexpr const char* kUsage =
    "usage: slam_eval GROUNDTRUTH.txt ESTIMATE.txt [options]\n"
    "\n"
    "ATE and RPE of a TUM-format trajectory against ground truth, as the TUM RGB-D benchmark's\n"
    "evaluate_ate.py and evaluate_rpe.py define them.\n"
    "\n"
    "  --json                    print one JSON object instead of the summary\n"
    "  --plot FILE.svg           draw ground truth, aligned estimate and the error of each pair\n"
    "  --plot-plane xy|xz|yz     plane of the plot (default: xy, top-down)\n"
    "  --errors FILE.txt         write each ATE pair: stamp, ground truth and aligned estimate\n"
    "                            position, error (m), one line each\n"
    "  --rpe-delta SECONDS       time between the poses of an RPE pair (default: 1)\n"
    "  --max-difference SECONDS  association window for stamps (default: 0.02)\n"
    "  --offset SECONDS          time offset added to the estimate's stamps (default: 0)\n"
    "  --scale S                 scale applied to the estimate's positions (default: 1)\n"
    "  --align se3|sim3|none     alignment before ATE (default: se3, as evaluate_ate.py)\n"
    "  -h, --help                show this help\n"
    "\n"
    "Exit status: 0 ok, 1 bad input or evaluation impossible, 2 usage error.\n";

struct UsageError {
  std::string message;
};

struct Arguments {
  std::string groundtruth;
  std::string estimate;
  bool json = false;
  std::optional<std::string> plot;
  std::optional<slam::eval::PlotPlane> plot_plane;
  std::optional<std::string> errors;
  slam::eval::EvaluationOptions options;
  bool help = false;
};

double parse_number(std::string_view flag, std::string_view text) {
  double value = 0.0;
  const char* first = text.data();
  const char* last = text.data() + text.size();
  if (first != last && *first == '+') ++first;
  const auto [ptr, ec] = std::from_chars(first, last, value);
  if (text.empty() || ec != std::errc() || ptr != last || !std::isfinite(value)) {
    throw UsageError{std::string(flag) + ": not a number: '" + std::string(text) + "'"};
  }
  return value;
}

double parse_positive(std::string_view flag, std::string_view text) {
  const double v = parse_number(flag, text);
  if (!(v > 0.0)) throw UsageError{std::string(flag) + " must be > 0, got " + std::string(text)};
  return v;
}

Arguments parse(int argc, char** argv) {
  Arguments args;
  std::vector<std::string> positional;
  for (int i = 1; i < argc; ++i) {
    std::string_view arg = argv[i];
    if (arg == "--") {
      for (++i; i < argc; ++i) positional.emplace_back(argv[i]);
      break;
    }
    if (arg.size() < 2 || arg[0] != '-') {
      positional.emplace_back(arg);
      continue;
    }
    // --flag=value or --flag value.
    std::string_view flag = arg;
    std::optional<std::string_view> inline_value;
    if (const auto eq = arg.find('='); arg.starts_with("--") && eq != std::string_view::npos) {
      flag = arg.substr(0, eq);
      inline_value = arg.substr(eq + 1);
    }
    auto value = [&]() -> std::string_view {
      if (inline_value) return *inline_value;
      if (i + 1 >= argc) throw UsageError{std::string(flag) + " needs a value"};
      return argv[++i];
    };
    auto no_value = [&] {
      if (inline_value) throw UsageError{std::string(flag) + " takes no value"};
    };

    if (flag == "-h" || flag == "--help") {
      no_value();
      args.help = true;
    } else if (flag == "--json") {
      no_value();
      args.json = true;
    } else if (flag == "--plot") {
      const std::string_view v = value();
      if (v.empty()) throw UsageError{"--plot needs a file name"};
      args.plot = std::string(v);
    } else if (flag == "--errors") {
      const std::string_view v = value();
      if (v.empty()) throw UsageError{"--errors needs a file name"};
      args.errors = std::string(v);
    } else if (flag == "--plot-plane") {
      const std::string_view v = value();
      if (v == "xy") {
        args.plot_plane = slam::eval::PlotPlane::kXY;
      } else if (v == "xz") {
        args.plot_plane = slam::eval::PlotPlane::kXZ;
      } else if (v == "yz") {
        args.plot_plane = slam::eval::PlotPlane::kYZ;
      } else {
        throw UsageError{"--plot-plane must be xy, xz or yz, got '" + std::string(v) + "'"};
      }
    } else if (flag == "--rpe-delta") {
      args.options.rpe.delta_s = parse_positive(flag, value());
    } else if (flag == "--max-difference") {
      args.options.ate.max_difference_s = parse_positive(flag, value());
    } else if (flag == "--offset") {
      const double v = parse_number(flag, value());
      args.options.ate.offset_s = v;
      args.options.rpe.offset_s = v;
    } else if (flag == "--scale") {
      const double v = parse_positive(flag, value());
      args.options.ate.scale = v;
      args.options.rpe.scale = v;
    } else if (flag == "--align") {
      const std::string_view v = value();
      if (v == "se3") {
        args.options.ate.align = slam::eval::AlignmentKind::kSE3;
      } else if (v == "sim3") {
        args.options.ate.align = slam::eval::AlignmentKind::kSim3;
      } else if (v == "none") {
        args.options.ate.align = slam::eval::AlignmentKind::kNone;
      } else {
        throw UsageError{"--align must be se3, sim3 or none, got '" + std::string(v) + "'"};
      }
    } else {
      throw UsageError{"unknown option '" + std::string(flag) + "'"};
    }
  }
  if (args.help) return args;
  if (positional.size() != 2) {
    throw UsageError{"expected GROUNDTRUTH.txt and ESTIMATE.txt, got " +
                     std::to_string(positional.size()) + " file argument" +
                     (positional.size() == 1 ? "" : "s")};
  }
  args.groundtruth = positional[0];
  args.estimate = positional[1];
  return args;
}

std::vector<api::StampedPose> read(const std::string& path) {
  slam::io::TrajectoryReadReport report;
  std::vector<api::StampedPose> poses = slam::io::read_tum_trajectory(path, &report);
  if (report.repeated_stamps > 0) {
    std::fprintf(stderr, "slam_eval: note: %s: %zu repeated stamps merged (the last line wins)\n",
                 path.c_str(), report.repeated_stamps);
  }
  if (report.out_of_order > 0) {
    std::fprintf(stderr, "slam_eval: note: %s: %zu lines out of time order (sorted)\n",
                 path.c_str(), report.out_of_order);
  }
  return poses;
}

// One line per ATE pair, in the ground truth's frame: where the error of a run comes from.
void write_errors(const std::string& path, std::span<const api::StampedPose> gt,
                  std::span<const api::StampedPose> est, const slam::eval::AteResult& ate) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) throw slam::eval::EvalError("cannot write " + path);
  std::fprintf(f, "# t gt_x gt_y gt_z est_x est_y est_z error_m\n");
  for (const slam::eval::AtePair& pair : ate.pairs) {
    const Eigen::Vector3d& p_gt = gt[pair.gt_index].p;
    const Eigen::Vector3d p_est = slam::eval::aligned_position(ate, est[pair.est_index].p);
    std::fprintf(f, "%s %.6f %.6f %.6f %.6f %.6f %.6f %.6f\n",
                 gt[pair.gt_index].t.to_string().c_str(), p_gt.x(), p_gt.y(), p_gt.z(), p_est.x(),
                 p_est.y(), p_est.z(), pair.error_m);
  }
  if (std::fclose(f) != 0) throw slam::eval::EvalError("cannot write " + path);
}

int run(const Arguments& args) {
  const std::vector<api::StampedPose> gt = read(args.groundtruth);
  const std::vector<api::StampedPose> est = read(args.estimate);
  const slam::eval::Evaluation evaluation = slam::eval::evaluate(gt, est, args.options);
  const slam::eval::ReportLabels labels{args.groundtruth, args.estimate};

  if (args.plot) {
    slam::eval::PlotOptions plot;
    plot.plane = args.plot_plane.value_or(slam::eval::PlotPlane::kXY);
    plot.groundtruth_label = std::filesystem::path(args.groundtruth).filename().string();
    plot.estimate_label = std::filesystem::path(args.estimate).filename().string();
    if (!args.plot_plane) {
      const slam::eval::PlotPlane best = slam::eval::dominant_plane(gt);
      if (best != plot.plane) {
        const std::string name(slam::eval::to_string(best));
        std::fprintf(stderr,
                     "slam_eval: note: the ground truth spreads most in the %s plane; "
                     "--plot-plane %s may show it better\n",
                     name.c_str(), name.c_str());
      }
    }
    slam::eval::write_trajectory_svg(*args.plot, gt, est, evaluation.ate, plot);
  }

  if (args.errors) write_errors(*args.errors, gt, est, evaluation.ate);

  const std::string out = args.json ? slam::eval::format_json(evaluation, labels)
                                    : slam::eval::format_summary(evaluation, labels);
  std::fputs(out.c_str(), stdout);
  if (args.plot && !args.json) std::printf("plot written to %s\n", args.plot->c_str());
  if (std::fflush(stdout) != 0) {
    std::fprintf(stderr, "slam_eval: cannot write the output\n");
    return kExitEvalError;
  }
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  Arguments args;
  try {
    args = parse(argc, argv);
  } catch (const UsageError& e) {
    std::fprintf(stderr, "slam_eval: %s\n(run 'slam_eval --help' for the options)\n",
                 e.message.c_str());
    return kExitUsage;
  }
  if (args.help) {
    std::fputs(kUsage, stdout);
    return kExitOk;
  }
  try {
    return run(args);
  } catch (const slam::io::DatasetError& e) {
    std::fprintf(stderr, "slam_eval: %s\n", e.what());
  } catch (const slam::eval::EvalError& e) {
    std::fprintf(stderr, "slam_eval: %s\n", e.what());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "slam_eval: error: %s\n", e.what());
  }
  return kExitEvalError;
}
