// slam_run: runs an estimation pipeline over a recorded dataset folder and writes the estimated
// trajectory (TUM format), the run statistics (JSON) and, for pipelines that detect slip, the
// detected slip intervals (slip.txt format).
//
//   slam_run --dataset DIR [--pipeline omff|ims|odometry|wheels] [--out TRAJ.txt]
//            [--stats STATS.json] [--features points|points,lines|points,lines,planes|all]
//            [--slip-out SLIP.txt] [--encoder-weight slip|fixed|off] [--synchronous]
//            [--estimates-out ESTIMATES.csv] [--wheel-prior on|off] [--loop on|off]
//            [--geometric-loops on|off] [--floor-loops on|off] [--level-start on|off]
//            [--save-map FILE] [--load-map FILE] [--loops-out LOOPS.txt]
//            [--online-out TRAJ.txt] [--gap T0:T1] [--cover T0:T1]
//
// --gap T0:T1 withholds every sample stamped strictly between T0 and T1 (s): the robot is
// carried away unseen (a forced tracking loss). The stats then say when tracking came back:
// "gap" {"from_s", "to_s", "first_tracking_after_s", "first_relocalized_after_s"} (seconds after
// T1; null: never).
//
// --cover T0:T1 covers the lens: every colour frame stamped strictly between T0 and T1 (s) is
// delivered black (all zero, same size and format) with its depth zero (no valid pixel); the
// IMU and wheel samples keep coming (a realistic forced loss: the robot knows how it moves but
// sees nothing). The stats get "cover" {"from_s", "to_s", "estimates_covered" (stamped inside
// the cover; the visual pipelines give one per frame), "covered_estimates_tracking" (those that
// claimed kTracking: a blind camera must not), "first_tracking_after_s", "first_relocalized_after_s" (seconds after T1; null:
// never; a relocalization is an estimate with Estimate::relocalized), and, when the dataset has
// groundtruth.txt (visual pipelines), "relocalized_error_m" / "relocalized_error_rad" and
// "tracking_error_m" / "tracking_error_rad": the error of the published pose at the first
// relocalization (first tracking) after T1 relative to the last tracked pose before T0, i.e.
// the estimated motion across the cover against the true one (a wrong anchor shows as a large
// error; the drift before the cover does not count). --gap and --cover may be given together
// (at different times).
//
// --geometric-loops (default on; with --loop on) adds depth-geometry loops (docs/loop.md
// "Depth-geometry loops"); off: ORB place recognition alone. --floor-loops (default on; with
// --geometric-loops on) adds floor-texture loops within it (docs/loop.md "Floor-texture loops").
// --level-start (default on; IMS) takes a start from rest to be on a level floor: the tilt
// from the body, the rest of the specific force the accelerometer bias (docs/ims.md "Level
// start"); off for a robot that starts on a slope.
// --loop (default on) runs loop closure in the visual pipelines (docs/loop.md). The trajectory
// written to --out is then the final one: every pose re-expressed with the last correction of
// its keyframe, as the run ends (what the map now says the robot did). --online-out writes the
// poses as they were published, each with the correction known at its time. --loops-out lists
// the loop corrections, one line each: "t match_t kind inliers tx ty tz qx qy qz qw cue" (stamps
// in s; kind loop, relocalization or map_localized; then the camera at t in the matched
// keyframe's camera frame as verification measured it; then the cue: orb, depth for a
// depth-geometry loop, floor for a floor-texture loop). --save-map writes the map after the run; --load-map
// localizes the run in a saved map (its poses are then in the map's frame once localized).
//
// --wheel-prior off runs OMFF from the camera alone (the wheel and IMU samples are not handed
// to it): the ablation that shows what the wheels carry on a bare floor.
//
// --estimates-out writes one CSV line per slam::Estimate (every state, before initialization
// too), for plots such as slip_eval's: the header line names the columns
//   t,state,slip_factor,slipping,yaw_rate_diff_radps,frame_ms,points,lines,planes,
//   point_matches,line_matches,plane_matches,manhattan,keyframe,relocalized,issues,x_m,y_m,z_m
// (t in s with 9 decimals; state as slam::to_string(TrackingState); booleans 0/1; issues the
// FrameIssue names joined by '|', empty when none; x_m y_m z_m the position of the pose the
// trajectory file holds, T_world_camera or T_world_body, in every state, so that a stand-still
// run that never initializes can still be checked for drift and NaN).
//
// The dataset folder may also be given as the first positional argument (the older form).
// The visual pipelines (omff, ims) write the camera trajectory T_world_camera, comparable with
// the dataset's groundtruth.txt; the odometry pipelines write the body's, T_world_body, with the
// world frame at the body's start pose: compare it with groundtruth_body.txt.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "slam/core/run_stats.hpp"
#include "slam/geometry/stamped_pose.hpp"
#include "slam/io/dataset.hpp"
#include "slam/io/sensor_files.hpp"
#include "slam/io/trajectory.hpp"
#include "slam/system.hpp"

namespace {

constexpr const char* kUsage =
    "usage: slam_run --dataset DIR [--pipeline omff|ims|odometry|wheels] [--out TRAJ.txt]\n"
    "                [--stats STATS.json] [--features points|points,lines|points,lines,planes|all]\n"
    "                [--slip-out SLIP.txt] [--encoder-weight slip|fixed|off] [--synchronous]\n"
    "                [--estimates-out ESTIMATES.csv] [--wheel-prior on|off] [--loop on|off]\n"
    "                [--geometric-loops on|off] [--floor-loops on|off] [--level-start on|off]\n"
    "                [--save-map FILE] [--load-map FILE] [--loops-out LOOPS.txt] [--online-out TRAJ.txt]\n"
    "                [--gap T0:T1] [--cover T0:T1]\n";

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Args {
  std::filesystem::path dataset;
  slam::SystemOptions system;
  std::filesystem::path out = "estimate.txt";
  std::filesystem::path stats;
  std::filesystem::path slip_out;
  std::filesystem::path estimates_out;
  std::filesystem::path save_map;
  std::filesystem::path loops_out;
  std::filesystem::path online_out;
  std::optional<std::pair<double, double>> gap;    // s
  std::optional<std::pair<double, double>> cover;  // s
};

/// T0:T1 (s) of --gap or --cover; a UsageError naming `option` otherwise.
std::pair<double, double> parse_interval(const std::string& option, const std::string& v) {
  const auto colon = v.find(':');
  try {
    if (colon == std::string::npos) throw std::invalid_argument("no colon");
    std::size_t n0 = 0, n1 = 0;
    const double t0 = std::stod(v.substr(0, colon), &n0), t1 = std::stod(v.substr(colon + 1), &n1);
    if (n0 != colon || n1 != v.size() - colon - 1 || !std::isfinite(t0) || !std::isfinite(t1) || !(t1 > t0)) {
      throw std::invalid_argument("order");
    }
    return {t0, t1};
  } catch (const std::exception&) {
    throw UsageError(option + " takes T0:T1 in seconds with T0 < T1, not '" + v + "'");
  }
}

bool on_off(const std::string& option, const std::string& v) {
  if (v != "on" && v != "off") throw UsageError(option + " takes on or off, not '" + v + "'");
  return v == "on";
}

Args parse(int argc, char** argv) {
  Args a;
  bool have_dataset = false;
  const auto set_dataset = [&](const std::string& d) {
    if (have_dataset) throw UsageError("more than one dataset given");
    a.dataset = d;
    have_dataset = true;
  };
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw UsageError(arg + " needs a value");
      return argv[++i];
    };
    if (arg == "--dataset") set_dataset(value());
    else if (arg == "--pipeline") a.system.pipeline = value();
    else if (arg == "--out") a.out = value();
    else if (arg == "--stats") a.stats = value();
    else if (arg == "--features") a.system.features = value();
    else if (arg == "--slip-out") a.slip_out = value();
    else if (arg == "--encoder-weight") a.system.encoder_weight = value();
    else if (arg == "--synchronous") a.system.synchronous = true;
    else if (arg == "--estimates-out") a.estimates_out = value();
    else if (arg == "--wheel-prior") a.system.wheel_prior = on_off(arg, value());
    else if (arg == "--loop") a.system.loop = on_off(arg, value());
    else if (arg == "--geometric-loops") a.system.geometric_loops = on_off(arg, value());
    else if (arg == "--floor-loops") a.system.floor_loops = on_off(arg, value());
    else if (arg == "--level-start") a.system.level_start = on_off(arg, value());
    else if (arg == "--save-map") a.save_map = value();
    else if (arg == "--load-map") a.system.load_map = value();
    else if (arg == "--loops-out") a.loops_out = value();
    else if (arg == "--online-out") a.online_out = value();
    else if (arg == "--gap") a.gap = parse_interval(arg, value());
    else if (arg == "--cover") a.cover = parse_interval(arg, value());
    else if (arg == "--help" || arg == "-h") throw UsageError("help");
    else if (!arg.empty() && arg[0] == '-') throw UsageError("unknown option '" + arg + "'");
    else set_dataset(arg);
  }
  if (!have_dataset) throw UsageError("no dataset folder given (--dataset DIR)");
  if (!a.system.loop && (!a.save_map.empty() || !a.system.load_map.empty())) {
    throw UsageError("--save-map and --load-map need --loop on");
  }
  return a;
}

bool is_visual(const std::string& pipeline) { return pipeline != "odometry" && pipeline != "wheels"; }

void write_text(const std::filesystem::path& path, const std::string& text) {
  const auto tmp = std::filesystem::path(path.string() + ".tmp");
  {
    std::ofstream f(tmp, std::ios::binary);
    f << text;
    if (!f.flush()) throw std::runtime_error(path.string() + ": cannot write");
  }
  std::filesystem::rename(tmp, path);
}

constexpr const char* kEstimatesHeader =
    "t,state,slip_factor,slipping,yaw_rate_diff_radps,frame_ms,points,lines,planes,point_matches,"
    "line_matches,plane_matches,manhattan,keyframe,relocalized,issues,x_m,y_m,z_m\n";

/// One line of the --estimates-out CSV (see the header comment).
std::string estimate_csv_line(const slam::Estimate& e, bool camera_pose) {
  std::string issues = slam::issues_to_string(e.issues);
  for (char& c : issues) {
    if (c == ',') c = '|';
  }
  char buf[256];
  std::snprintf(buf, sizeof buf, ",%s,%.6g,%d,%.6g,%.4f,%d,%d,%d,%d,%d,%d,%d,%d,%d,", slam::to_string(e.state),
                e.slip_factor, e.slipping ? 1 : 0, e.yaw_rate_diff_radps, e.frame_ms, e.features.points,
                e.features.lines, e.features.planes, e.features.point_matches, e.features.line_matches,
                e.features.plane_matches, e.features.manhattan ? 1 : 0, e.keyframe ? 1 : 0, e.relocalized ? 1 : 0);
  const Eigen::Vector3d p = (camera_pose ? e.T_world_camera : e.T_world_body).translation();
  char pos[96];
  std::snprintf(pos, sizeof pos, ",%.6f,%.6f,%.6f", p.x(), p.y(), p.z());
  return e.t.to_string() + buf + issues + pos + "\n";
}

/// --cover: the frame as a covered lens gives it, black, its depth without a valid pixel.
void cover_frame(api::ImageFrame* f) {
  for (api::Image* img : {&f->color, &f->depth}) {
    if (img->data) img->data = std::make_shared<const std::vector<std::uint8_t>>(img->data->size(), std::uint8_t{0});
  }
}

/// What --cover records for the stats (see the header comment).
struct CoverWatch {
  std::size_t frames = 0, tracking = 0;
  std::optional<api::StampedPose> before;  // the last tracked published pose at or before T0
  std::optional<api::StampedPose> first_tracking, first_relocalized;
};

/// The ground-truth pose nearest to t, within 6 ms (the simulator writes it at 100 Hz).
std::optional<Eigen::Isometry3d> truth_at(const std::vector<api::StampedPose>& truth, api::Time t) {
  const auto it = std::lower_bound(truth.begin(), truth.end(), t,
                                   [](const api::StampedPose& p, api::Time x) { return p.t < x; });
  const api::StampedPose* best = nullptr;
  double best_dt = 0.006;
  for (auto c = it == truth.begin() ? it : std::prev(it); c != truth.end() && c <= it; ++c) {
    const double dt = std::abs(api::seconds_between(c->t, t));
    if (dt <= best_dt) {
      best_dt = dt;
      best = &*c;
    }
  }
  if (!best) return std::nullopt;
  return slam::geometry::to_isometry(*best);
}

/// The error of the estimated motion before -> after against the true one: {m, rad}, NaN when
/// the ground truth does not cover both stamps.
std::pair<double, double> motion_error(const std::vector<api::StampedPose>& truth, const api::StampedPose& before,
                                       const api::StampedPose& after) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const auto gt_before = truth_at(truth, before.t), gt_after = truth_at(truth, after.t);
  if (!gt_before || !gt_after) return {nan, nan};
  const Eigen::Isometry3d est = slam::geometry::to_isometry(before).inverse() * slam::geometry::to_isometry(after);
  const Eigen::Isometry3d gt = gt_before->inverse() * *gt_after;
  const Eigen::Isometry3d err = gt.inverse() * est;
  return {err.translation().norm(), Eigen::AngleAxisd(err.linear()).angle()};
}

int run(const Args& a) {
  slam::io::PlayerOptions po;
  po.decode_images = is_visual(a.system.pipeline);  // the odometry pipelines do not look at images
  slam::io::DatasetPlayer player(a.dataset, po);
  if (!is_visual(a.system.pipeline) && !player.files().wheels) {
    throw std::runtime_error(a.dataset.string() + ": the " + a.system.pipeline + " pipeline needs wheels.txt");
  }
  const bool camera_poses = is_visual(a.system.pipeline);
  // Published poses with the correction in them, re-expressed with the last one at the end.
  struct Published {
    api::Time t;
    Eigen::Isometry3d T_world_x, T_world_odom;
  };
  std::vector<Published> published;
  std::optional<double> gap_tracking, gap_relocalized;  // s after the gap
  CoverWatch cover;
  std::shared_ptr<const slam::LoopCorrection> last_correction;
  std::string loops_text = "# t match_t kind inliers tx ty tz qx qy qz qw cue\n";
  slam::RunStats stats;
  std::string estimates_csv = kEstimatesHeader;
  const bool want_estimates = !a.estimates_out.empty();
  if (!a.save_map.empty() && !is_visual(a.system.pipeline)) {
    throw std::runtime_error("--save-map: the " + a.system.pipeline + " pipeline has no map");
  }
  auto system = slam::create_system(a.system, player.calibration(), [&](const slam::Estimate& e) {
    // Poses before initialization are not estimates of anything: they stay out of the file.
    if (e.state == slam::TrackingState::kTracking || e.state == slam::TrackingState::kLost) {
      published.push_back({e.t, camera_poses ? e.T_world_camera : e.T_world_body, e.T_world_odom});
    }
    if (e.loop) {
      last_correction = e.loop;
      const Eigen::Vector3d p = e.loop->T_match_camera.translation();
      const Eigen::Quaterniond q(e.loop->T_match_camera.linear());
      char line[320];
      std::snprintf(line, sizeof line, "%s %s %s %d %.6f %.6f %.6f %.9f %.9f %.9f %.9f %s\n", e.loop->t.to_string().c_str(),
                    e.loop->match_t.to_string().c_str(), slam::to_string(e.loop->kind), e.loop->inliers, p.x(), p.y(),
                    p.z(), q.x(), q.y(), q.z(), q.w(), slam::to_string(e.loop->cue));
      loops_text += line;
    }
    stats.add(e);
    if (a.gap && e.t.seconds() >= a.gap->second) {
      const double after = e.t.seconds() - a.gap->second;
      if (e.state == slam::TrackingState::kTracking && !gap_tracking) gap_tracking = after;
      if (e.relocalized && !gap_relocalized) gap_relocalized = after;
    }
    if (a.cover) {
      const double t = e.t.seconds();
      const bool tracking = e.state == slam::TrackingState::kTracking;
      const auto pose = [&] { return slam::geometry::to_stamped_pose(e.t, camera_poses ? e.T_world_camera : e.T_world_body); };
      if (t <= a.cover->first) {
        if (tracking) cover.before = pose();
      } else if (t < a.cover->second) {
        ++cover.frames;
        cover.tracking += tracking ? 1 : 0;
      } else {
        if (tracking && !cover.first_tracking) cover.first_tracking = pose();
        if (e.relocalized && !cover.first_relocalized) cover.first_relocalized = pose();
      }
    }
    if (want_estimates) estimates_csv += estimate_csv_line(e, camera_poses);
  });
  const auto t0 = std::chrono::steady_clock::now();
  std::size_t imu = 0, wheels = 0, frames = 0;
  while (auto sample = player.next()) {
    const double t = std::visit([](const auto& s) { return s.t.seconds(); }, *sample);
    if (a.gap && t > a.gap->first && t < a.gap->second) continue;
    if (a.cover && t > a.cover->first && t < a.cover->second) {
      if (auto* frame = std::get_if<api::ImageFrame>(&*sample)) cover_frame(frame);
    }
    std::visit([&](const auto& s) { system->push(s); }, *sample);
    if (std::holds_alternative<api::ImuSample>(*sample)) ++imu;
    else if (std::holds_alternative<api::WheelSample>(*sample)) ++wheels;
    else ++frames;
  }
  system->finish();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::vector<api::StampedPose> trajectory, online;
  trajectory.reserve(published.size());
  for (const auto& p : published) {
    online.push_back(slam::geometry::to_stamped_pose(p.t, p.T_world_x));
    trajectory.push_back(slam::geometry::to_stamped_pose(
        p.t, last_correction ? slam::apply_loop_correction(*last_correction, p.t, p.T_world_x, p.T_world_odom)
                             : p.T_world_x));
  }
  slam::io::write_tum_trajectory(a.out, trajectory);
  if (!a.online_out.empty()) slam::io::write_tum_trajectory(a.online_out, online);
  if (!a.loops_out.empty()) write_text(a.loops_out, loops_text);
  if (!a.save_map.empty()) system->save_map(a.save_map.string());
  const auto gap_json = [&]() -> std::map<std::string, std::map<std::string, double>> {
    std::map<std::string, std::map<std::string, double>> out;
    const double never = std::numeric_limits<double>::quiet_NaN();
    if (a.gap) {
      out["gap"] = {{"from_s", a.gap->first},
                    {"to_s", a.gap->second},
                    {"first_tracking_after_s", gap_tracking.value_or(never)},
                    {"first_relocalized_after_s", gap_relocalized.value_or(never)}};
    }
    if (a.cover) {
      const auto after = [&](const std::optional<api::StampedPose>& p) {
        return p ? p->t.seconds() - a.cover->second : never;
      };
      auto& c = out["cover"];
      c = {{"from_s", a.cover->first},
           {"to_s", a.cover->second},
           {"estimates_covered", static_cast<double>(cover.frames)},
           {"covered_estimates_tracking", static_cast<double>(cover.tracking)},
           {"first_tracking_after_s", after(cover.first_tracking)},
           {"first_relocalized_after_s", after(cover.first_relocalized)}};
      const auto truth_file = a.dataset / "groundtruth.txt";
      if (camera_poses && std::filesystem::exists(truth_file)) {
        const auto truth = slam::io::read_tum_trajectory(truth_file);
        for (const auto& [name, pose] : {std::pair{std::string("relocalized"), cover.first_relocalized},
                                         std::pair{std::string("tracking"), cover.first_tracking}}) {
          const auto err = cover.before && pose ? motion_error(truth, *cover.before, *pose) : std::pair{never, never};
          c[name + "_error_m"] = err.first;
          c[name + "_error_rad"] = err.second;
        }
      }
    }
    return out;
  };
  if (!a.stats.empty()) {
    write_text(a.stats, stats.to_json({{"pipeline", system->name()},
                                       {"feature_set", a.system.features},
                                       {"encoder_weight", a.system.encoder_weight},
                                       {"wheel_prior", a.system.wheel_prior ? "on" : "off"},
                                       {"level_start", a.system.level_start ? "on" : "off"},
                                       {"loop", a.system.loop && camera_poses ? "on" : "off"},
                                       {"dataset", a.dataset.string()},
                                       {"trajectory_frame", camera_poses ? "T_world_camera" : "T_world_body"}},
                                      system->counters(), gap_json()));
  }
  if (want_estimates) write_text(a.estimates_out, estimates_csv);
  if (!a.slip_out.empty()) {
    std::string text = std::string(slam::io::kSlipHeader) + "\n";
    for (const auto& s : system->slip_events()) {
      text += slam::io::format_slip_line(api::SlipInterval{s.t_start, s.t_end, s.wheel}) + "\n";
    }
    write_text(a.slip_out, text);
  }
  for (const auto& w : player.report().warnings) std::fprintf(stderr, "slam_run: warning: %s\n", w.c_str());
  std::printf("slam_run: %s on %s: %zu frames, %zu wheel, %zu IMU samples in %.2f s; %zu/%zu estimates "
              "tracked, %zu loops -> %s (%zu poses, %s)\n",
              system->name().c_str(), a.dataset.c_str(), frames, wheels, imu, wall, stats.frames_tracked(),
              stats.frames(), stats.loops_accepted(), a.out.c_str(), trajectory.size(), camera_poses ? "T_world_camera" : "T_world_body");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(parse(argc, argv));
  } catch (const UsageError& e) {
    if (std::string(e.what()) == "help") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    std::fprintf(stderr, "slam_run: %s\n%s", e.what(), kUsage);
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "slam_run: %s\n", e.what());
    return 1;
  }
}
