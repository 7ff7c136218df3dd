// rgbd_baseline: OpenCV contrib's frame-to-frame RGB-D odometry (cv::rgbd::RgbdOdometry,
// ICPOdometry, RgbdICPOdometry) over a dataset folder, as the peer baseline of the OMFF pipeline
// (issue 4). Writes the camera trajectory (TUM format, T_world_camera) and stats.json in the
// shape slam_run writes (slam::RunStats).
//
//   rgbd_baseline --dataset DIR --method rgbd|icp|rgbd_icp --out TRAJ.txt [--stats STATS.json]
//                 [--threads N] [--min-depth M] [--max-depth M] [--max-frames N]
//
// Each frame is registered against the previous one with OpenCV's default parameters (a user
// picking the peer gets these). compute(current, previous) gives T_previous_current, chained into
// T_world_camera; the first pose is the ground truth's camera pose nearest the first frame
// (identity without groundtruth.txt). When compute() returns false, the frame is marked lost
// (not tracked) and the previous relative motion is applied instead (constant velocity); the
// next frame is registered against this one. Frames without depth or of another size than the
// calibration are marked lost with their issue and predicted the same way.
// frame_ms is the time of depth conversion, OpenCV's frame preparation (pyramids, normals) and
// compute(), on --threads OpenCV threads (default 1, as the pipelines' one-thread figure); image
// decoding is not counted. The stats also hold frame_cpu_ms {median, p90, p99, ...}: the same
// work in CPU time of the calling thread, which the other load of a shared machine inflates
// less than the wall time (with --threads 1 OpenCV works on the calling thread only).

#include <chrono>
#include <ctime>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/rgbd.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "slam/core/run_stats.hpp"
#include "slam/geometry/stamped_pose.hpp"
#include "slam/io/dataset.hpp"
#include "slam/io/trajectory.hpp"

namespace {

constexpr const char* kUsage =
    "usage: rgbd_baseline --dataset DIR --method rgbd|icp|rgbd_icp --out TRAJ.txt\n"
    "                     [--stats STATS.json] [--threads N] [--min-depth M] [--max-depth M]\n"
    "                     [--max-frames N]\n";

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Args {
  std::filesystem::path dataset;
  std::string method;
  std::filesystem::path out;
  std::filesystem::path stats;
  int threads = 1;
  std::optional<double> min_depth_m;  ///< OpenCV's default (0) unless given
  std::optional<double> max_depth_m;  ///< OpenCV's default (4 m) unless given
  std::size_t max_frames = 0;         ///< 0: all
};

double parse_double(const std::string& flag, const std::string& text) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || !std::isfinite(v)) throw UsageError(flag + ": not a number: '" + text + "'");
  return v;
}

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw UsageError(arg + " needs a value");
      return argv[++i];
    };
    if (arg == "--dataset") a.dataset = value();
    else if (arg == "--method") a.method = value();
    else if (arg == "--out") a.out = value();
    else if (arg == "--stats") a.stats = value();
    else if (arg == "--threads") a.threads = static_cast<int>(parse_double(arg, value()));
    else if (arg == "--min-depth") a.min_depth_m = parse_double(arg, value());
    else if (arg == "--max-depth") a.max_depth_m = parse_double(arg, value());
    else if (arg == "--max-frames") a.max_frames = static_cast<std::size_t>(parse_double(arg, value()));
    else if (arg == "--help" || arg == "-h") throw UsageError("help");
    else throw UsageError("unknown argument '" + arg + "'");
  }
  if (a.dataset.empty()) throw UsageError("no dataset folder given (--dataset DIR)");
  if (a.out.empty()) throw UsageError("no trajectory file given (--out TRAJ.txt)");
  if (a.method != "rgbd" && a.method != "icp" && a.method != "rgbd_icp") {
    throw UsageError("--method must be rgbd, icp or rgbd_icp, got '" + a.method + "'");
  }
  if (a.threads < 1) throw UsageError("--threads must be >= 1");
  return a;
}

cv::Ptr<cv::rgbd::Odometry> make_odometry(const Args& a, const cv::Mat& K) {
  const auto min_depth = static_cast<float>(a.min_depth_m.value_or(cv::rgbd::Odometry::DEFAULT_MIN_DEPTH()));
  const auto max_depth = static_cast<float>(a.max_depth_m.value_or(cv::rgbd::Odometry::DEFAULT_MAX_DEPTH()));
  if (a.method == "rgbd") return cv::rgbd::RgbdOdometry::create(K, min_depth, max_depth);
  if (a.method == "icp") return cv::rgbd::ICPOdometry::create(K, min_depth, max_depth);
  return cv::rgbd::RgbdICPOdometry::create(K, min_depth, max_depth);
}

/// The ground-truth pose nearest in time to t, when there is a ground truth.
std::optional<Eigen::Isometry3d> nearest_pose(const std::vector<api::StampedPose>& poses, api::Time t) {
  if (poses.empty()) return std::nullopt;
  const api::StampedPose* best = &poses.front();
  for (const auto& p : poses) {
    if (std::abs(p.t.ns() - t.ns()) < std::abs(best->t.ns() - t.ns())) best = &p;
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = best->p;
  T.linear() = Eigen::Quaterniond(best->q_xyzw.w(), best->q_xyzw.x(), best->q_xyzw.y(), best->q_xyzw.z())
                   .normalized()
                   .toRotationMatrix();
  return T;
}

/// CPU time of the calling thread (ms).
double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

/// Wraps an api::Image's pixels without copying (the image must outlive the Mat).
cv::Mat wrap(const api::Image& image) {
  int type = CV_8UC1;
  switch (image.format) {
    case api::PixelFormat::kRgb8:
    case api::PixelFormat::kBgr8:
      type = CV_8UC3;
      break;
    case api::PixelFormat::kMono8:
      type = CV_8UC1;
      break;
    case api::PixelFormat::kDepthU16:
      type = CV_16UC1;
      break;
    case api::PixelFormat::kDepthF32:
      type = CV_32FC1;
      break;
  }
  return cv::Mat(image.height, image.width, type, const_cast<std::uint8_t*>(image.data->data()), image.step);
}

/// Gray 8-bit image and depth in float metres with NaN where there is none, as OpenCV's
/// odometry_evaluation sample prepares them.
void convert(const api::ImageFrame& frame, cv::Mat& gray, cv::Mat& depth_m) {
  const cv::Mat color = wrap(frame.color);
  if (frame.color.format == api::PixelFormat::kBgr8) cv::cvtColor(color, gray, cv::COLOR_BGR2GRAY);
  else if (frame.color.format == api::PixelFormat::kRgb8) cv::cvtColor(color, gray, cv::COLOR_RGB2GRAY);
  else gray = color.clone();
  const cv::Mat depth = wrap(frame.depth);
  if (frame.depth.format == api::PixelFormat::kDepthU16) {
    depth.convertTo(depth_m, CV_32FC1, 1.0 / frame.depth.depth_scale);
    depth_m.setTo(std::numeric_limits<float>::quiet_NaN(), depth == 0);
  } else {
    depth_m = depth.clone();
    depth_m.setTo(std::numeric_limits<float>::quiet_NaN(), depth_m <= 0);
  }
}

int run(const Args& a) {
  cv::setNumThreads(a.threads);
  slam::io::DatasetPlayer player(a.dataset);
  const api::Calibration& calib = player.calibration();
  const cv::Mat K = (cv::Mat_<float>(3, 3) << static_cast<float>(calib.camera.fx), 0.f,
                     static_cast<float>(calib.camera.cx), 0.f, static_cast<float>(calib.camera.fy),
                     static_cast<float>(calib.camera.cy), 0.f, 0.f, 1.f);
  if (!calib.camera.distortion.empty()) {
    for (const double d : calib.camera.distortion) {
      if (d != 0.0) {
        std::fprintf(stderr, "rgbd_baseline: warning: the calibration has lens distortion; OpenCV's odometry "
                             "assumes a pinhole camera and the images are used as they are\n");
        break;
      }
    }
  }
  const cv::Ptr<cv::rgbd::Odometry> odometry = make_odometry(a, K);

  std::vector<api::StampedPose> gt;
  if (auto g = player.ground_truth(slam::io::GroundTruthFrame::kCamera)) gt = std::move(g->poses);

  slam::RunStats stats;
  std::vector<api::StampedPose> trajectory;
  cv::Ptr<cv::rgbd::OdometryFrame> previous;
  std::optional<api::Time> previous_t;
  Eigen::Isometry3d T_world_camera = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_prev_curr_last = Eigen::Isometry3d::Identity();  // the last relative motion
  std::size_t frames = 0, failures = 0;
  std::vector<double> cpu_ms;
  const auto wall0 = std::chrono::steady_clock::now();

  while (auto sample = player.next()) {
    const auto* frame = std::get_if<api::ImageFrame>(&*sample);
    if (!frame) continue;
    if (a.max_frames > 0 && frames >= a.max_frames) break;
    ++frames;
    slam::Estimate e;
    e.t = frame->t;
    e.state = slam::TrackingState::kTracking;

    const auto t0 = std::chrono::steady_clock::now();
    const double cpu0 = thread_cpu_ms();
    cv::Ptr<cv::rgbd::OdometryFrame> current;
    if (previous_t && frame->t <= *previous_t) {
      e.issues |= slam::kIssueBadTimestamp;  // skipped: the chain is not advanced
    } else if (frame->color.empty()) {
      e.issues |= slam::kIssueBlackImage;
    } else if (frame->depth.empty()) {
      e.issues |= slam::kIssueNoDepth;
    } else if (frame->color.width != calib.camera.width || frame->color.height != calib.camera.height ||
               frame->depth.width != frame->color.width || frame->depth.height != frame->color.height) {
      e.issues |= slam::kIssueSizeMismatch;
    } else {
      cv::Mat gray, depth_m;
      convert(*frame, gray, depth_m);
      current = cv::makePtr<cv::rgbd::OdometryFrame>(gray, depth_m);
      odometry->prepareFrameCache(current, cv::rgbd::OdometryFrame::CACHE_ALL);
    }
    const auto t_prepared = std::chrono::steady_clock::now();

    bool advance = true;
    if (e.issues & slam::kIssueBadTimestamp) {
      advance = false;
      e.state = slam::TrackingState::kLost;
    } else if (!previous_t) {
      // The first frame: the start of the chain.
      T_world_camera = nearest_pose(gt, frame->t).value_or(Eigen::Isometry3d::Identity());
      if (!current) e.state = slam::TrackingState::kLost;
    } else {
      Eigen::Isometry3d T_prev_curr = T_prev_curr_last;
      bool ok = false;
      if (current && previous) {
        cv::Mat Rt;
        try {
          ok = odometry->compute(current, previous, Rt);
        } catch (const cv::Exception& ex) {
          std::fprintf(stderr, "rgbd_baseline: frame %s: OpenCV: %s\n", frame->t.to_string().c_str(), ex.what());
          ok = false;
        }
        if (ok) {
          Eigen::Matrix4d M;
          for (int r = 0; r < 4; ++r) {
            for (int c = 0; c < 4; ++c) M(r, c) = Rt.at<double>(r, c);
          }
          if (!M.allFinite()) {
            ok = false;
          } else {
            T_prev_curr.matrix() = M;
            // Re-orthonormalize the rotation (Rt is double, but be safe against drift of the chain).
            T_prev_curr.linear() = Eigen::Quaterniond(T_prev_curr.linear()).normalized().toRotationMatrix();
          }
        }
      }
      if (!ok) {
        e.state = slam::TrackingState::kLost;
        if (current) e.issues |= slam::kIssueOptimizerFailed;
        ++failures;
      } else {
        T_prev_curr_last = T_prev_curr;
      }
      T_world_camera = T_world_camera * T_prev_curr;
    }
    const auto t1 = std::chrono::steady_clock::now();
    cpu_ms.push_back(thread_cpu_ms() - cpu0);
    e.frame_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
    e.stages = {{"prepare", std::chrono::duration<double, std::milli>(t_prepared - t0).count()},
                {"compute", std::chrono::duration<double, std::milli>(t1 - t_prepared).count()}};
    e.T_world_camera = T_world_camera;
    e.T_world_body = T_world_camera * calib.T_body_camera.inverse();
    stats.add(e);
    if (advance) {
      trajectory.push_back(slam::geometry::to_stamped_pose(frame->t, T_world_camera));
      previous = current;  // null after a bad frame: the next one is then predicted too
      previous_t = frame->t;
    }
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  if (trajectory.empty()) throw std::runtime_error(a.dataset.string() + ": no camera frames");
  slam::io::write_tum_trajectory(a.out, trajectory);
  if (!a.stats.empty()) {
    const auto tmp = std::filesystem::path(a.stats.string() + ".tmp");
    {
      std::ofstream f(tmp, std::ios::binary);
      auto j = nlohmann::json::parse(stats.to_json({{"pipeline", "opencv_" + a.method},
                                                     {"method", a.method},
                                                     {"dataset", a.dataset.string()},
                                                     {"opencv_version", CV_VERSION},
                                                     {"opencv_threads", std::to_string(a.threads)},
                                                     {"trajectory_frame", "T_world_camera"}}));
      const slam::Percentiles cpu = slam::percentiles(cpu_ms);
      j["frame_cpu_ms"] = {{"median", cpu.median}, {"p90", cpu.p90}, {"p99", cpu.p99},
                           {"mean", cpu.mean},     {"max", cpu.max}, {"count", cpu.count}};
      j["failures"] = failures;
      f << j.dump(2) << "\n";
      if (!f.flush()) throw std::runtime_error(a.stats.string() + ": cannot write");
    }
    std::filesystem::rename(tmp, a.stats);
  }
  const auto ft = stats.frame_time_ms();
  const slam::Percentiles cpu = slam::percentiles(cpu_ms);
  std::printf("rgbd_baseline: opencv %s on %s: %zu frames in %.1f s, %zu tracked, %zu failures; "
              "frame time median %.1f ms, p99 %.1f ms (CPU %.1f / %.1f ms) -> %s\n",
              a.method.c_str(), a.dataset.c_str(), frames, wall, stats.frames_tracked(), failures, ft.median, ft.p99,
              cpu.median, cpu.p99, a.out.c_str());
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
    std::fprintf(stderr, "rgbd_baseline: %s\n%s", e.what(), kUsage);
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rgbd_baseline: %s\n", e.what());
    return 1;
  }
}
