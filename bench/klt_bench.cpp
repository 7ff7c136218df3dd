// KLT front end on recorded datasets: runs slam::klt::Tracker over the camera frames of each
// dataset (decoding is not timed) and prints the per-frame time (median, p90, p99, max, and per
// stage), the track counts, and the tracks' agreement with the ground-truth camera motion: for a
// track with depth in the previous frame, the previous point moved by the true relative pose and
// projected into the current frame, against where the tracker put it (px).
//
//   klt_bench DATASET... [--frames N] [--skip N] [--no-depth] [--features N] [--cv-threads N]
//                [--window PX] [--refill R] [--eigen-ratio R]
//
// --cv-threads N calls cv::setNumThreads(N) first (1: everything on the calling thread).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <map>
#include <string>
#include <vector>
#include <ctime>

#include <opencv2/core/utility.hpp>

#include "slam/geometry/camera.hpp"
#include "slam/geometry/stamped_pose.hpp"
#include "slam/io/dataset.hpp"
#include "slam/io/trajectory.hpp"
#include "slam/klt/tracker.hpp"

namespace {

double thread_cpu_ms() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const std::size_t i = static_cast<std::size_t>(std::min<double>(v.size() - 1, std::floor(p * (v.size() - 1) + 0.5)));
  return v[i];
}

using slam::geometry::to_isometry;

// Ground-truth pose at t, interpolated between the neighbouring poses (nullopt outside).
std::optional<Eigen::Isometry3d> pose_at(const std::vector<api::StampedPose>& gt, api::Time t) {
  auto it = std::lower_bound(gt.begin(), gt.end(), t,
                             [](const api::StampedPose& p, api::Time s) { return p.t < s; });
  if (it == gt.end()) return std::nullopt;
  if (it->t == t) return to_isometry(*it);
  if (it == gt.begin()) return std::nullopt;
  const api::StampedPose& b = *it;
  const api::StampedPose& a = *(it - 1);
  const double s = api::seconds_between(t, a.t) / api::seconds_between(b.t, a.t);
  const Eigen::Quaterniond qa(a.q_xyzw[3], a.q_xyzw[0], a.q_xyzw[1], a.q_xyzw[2]);
  const Eigen::Quaterniond qb(b.q_xyzw[3], b.q_xyzw[0], b.q_xyzw[1], b.q_xyzw[2]);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = qa.normalized().slerp(s, qb.normalized()).toRotationMatrix();
  T.translation() = (1 - s) * a.p + s * b.p;
  return T;
}

struct Args {
  std::vector<std::string> datasets;
  long frames = -1;
  long skip = 0;
  bool depth = true;
  int features = 150;
  int cv_threads = -1;  // -1: OpenCV's default
  int window = 0;        // 0: the tracker's default
  double refill = 0.0;   // 0: the tracker's default
  double eigen_ratio = -1.0;  // < 0: the tracker's default
};

void run(const std::string& dir, const Args& args) {
  slam::io::DatasetPlayer player(dir);
  const api::Calibration& cal = player.calibration();
  slam::klt::TrackerOptions o;
  o.max_features = args.features;
  if (args.window > 0) o.klt_window_px = args.window;
  if (args.refill > 0.0) o.refill_ratio = args.refill;
  if (args.eigen_ratio >= 0.0) o.min_window_eigen_ratio = args.eigen_ratio;
  slam::klt::Tracker tracker(cal.camera, o);
  const slam::geometry::PinholeCamera camera(cal.camera);
  std::vector<api::StampedPose> gt;
  if (auto g = player.ground_truth(slam::io::GroundTruthFrame::kCamera)) gt = g->poses;

  std::vector<double> cpu, total, pyramid, flow, ransac, detect, tracks, reproj, with_depth;
  long n = 0, skipped = 0, detected = 0, tracked = 0, previous = 0, fb = 0, border = 0, rs = 0,
       lost = 0;
  std::map<std::uint64_t, slam::klt::Track> last;
  std::optional<Eigen::Isometry3d> T_world_last;
  while (auto s = player.next()) {
    auto* f = std::get_if<api::ImageFrame>(&*s);
    if (!f) continue;
    if (skipped < args.skip) {
      ++skipped;
      continue;
    }
    if (args.frames >= 0 && n >= args.frames) break;
    api::ImageFrame frame = *f;
    if (!args.depth) frame.depth = api::Image{};
    const double c0 = thread_cpu_ms();
    const slam::klt::TrackedFrame out = tracker.track(frame);
    cpu.push_back(thread_cpu_ms() - c0);
    ++n;
    const slam::klt::TrackerStats& st = out.stats;
    total.push_back(st.total_ms);
    pyramid.push_back(st.pyramid_ms);
    flow.push_back(st.flow_ms);
    ransac.push_back(st.ransac_ms);
    detect.push_back(st.detect_ms);
    tracks.push_back(static_cast<double>(out.tracks.size()));
    with_depth.push_back(static_cast<double>(st.with_depth));
    detected += st.detected;
    tracked += st.tracked;
    previous += st.previous;
    fb += st.rejected_fb;
    border += st.rejected_border;
    rs += st.rejected_ransac;
    lost += st.lost_flow;
    // Agreement with the true motion (tracks with depth in the previous frame).
    const std::optional<Eigen::Isometry3d> T_world_cur = gt.empty() ? std::nullopt : pose_at(gt, out.t);
    if (T_world_cur && T_world_last) {
      const Eigen::Isometry3d T_cur_last = T_world_cur->inverse() * *T_world_last;
      for (const slam::klt::Track& t : out.tracks) {
        auto it = last.find(t.id);
        if (it == last.end() || !std::isfinite(it->second.depth_m)) continue;
        const Eigen::Vector3d p_last = Eigen::Vector3d(it->second.xy_normalized.homogeneous()) * it->second.depth_m;
        if (auto uv = camera.project(T_cur_last * p_last)) reproj.push_back((*uv - t.uv_px).norm());
      }
    }
    last.clear();
    for (const slam::klt::Track& t : out.tracks) last[t.id] = t;
    T_world_last = T_world_cur;
  }
  std::printf("%s: %ld frames %dx%d, depth %s, max_features %d, window %d px, refill %.2f, "
              "eigen ratio %.2f\n",
              dir.c_str(), n, cal.camera.width, cal.camera.height, args.depth ? "on" : "off",
              args.features, o.klt_window_px, o.refill_ratio, o.min_window_eigen_ratio);
  std::printf("  track() ms: median %.2f  p90 %.2f  p99 %.2f  max %.2f  mean %.2f\n",
              percentile(total, 0.5), percentile(total, 0.9), percentile(total, 0.99),
              percentile(total, 1.0), [&] { double s = 0; for (double x : total) s += x; return total.empty() ? 0.0 : s / total.size(); }());
  std::printf("  track() thread CPU ms: median %.2f  p90 %.2f  p99 %.2f  max %.2f\n",
              percentile(cpu, 0.5), percentile(cpu, 0.9), percentile(cpu, 0.99),
              percentile(cpu, 1.0));
  std::printf("  stage medians ms: pyramid %.2f  flow %.2f  ransac %.2f  detect %.2f\n",
              percentile(pyramid, 0.5), percentile(flow, 0.5), percentile(ransac, 0.5),
              percentile(detect, 0.5));
  std::printf("  tracks per frame: median %.0f  min %.0f; with depth: median %.0f\n",
              percentile(tracks, 0.5), percentile(tracks, 0.0), percentile(with_depth, 0.5));
  std::printf("  of %ld previous tracks: %ld tracked (%.1f%%), %ld flow lost, %ld fb, %ld border, %ld ransac; %ld detected (%.1f per frame)\n",
              previous, tracked, previous ? 100.0 * tracked / previous : 0.0, lost, fb, border, rs,
              detected, n ? static_cast<double>(detected) / n : 0.0);
  if (!reproj.empty()) {
    std::printf("  vs true motion (%zu tracks with depth): median %.3f px, p90 %.3f px, p99 %.3f px\n",
                reproj.size(), percentile(reproj, 0.5), percentile(reproj, 0.9),
                percentile(reproj, 0.99));
  }
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> long {
      if (i + 1 >= argc) {
        std::cerr << a << " needs a value\n";
        std::exit(2);
      }
      return std::atol(argv[++i]);
    };
    if (a == "--frames") args.frames = value();
    else if (a == "--skip") args.skip = value();
    else if (a == "--features") args.features = static_cast<int>(value());
    else if (a == "--no-depth") args.depth = false;
    else if (a == "--cv-threads") args.cv_threads = static_cast<int>(value());
    else if (a == "--window") args.window = static_cast<int>(value());
    else if (a == "--refill") args.refill = std::atof(argv[++i]);
    else if (a == "--eigen-ratio") args.eigen_ratio = std::atof(argv[++i]);
    else if (!a.empty() && a[0] == '-') {
      std::cerr << "unknown option " << a << "\n";
      return 2;
    } else {
      args.datasets.push_back(a);
    }
  }
  if (args.datasets.empty()) {
    std::cerr << "usage: klt_bench DATASET... [--frames N] [--skip N] [--no-depth] [--features N] [--cv-threads N] [--window PX] [--refill R] [--eigen-ratio R]\n";
    return 2;
  }
  if (args.cv_threads >= 0) cv::setNumThreads(args.cv_threads);
  std::printf("OpenCV threads: %d\n", cv::getNumThreads());
  try {
    for (const std::string& d : args.datasets) run(d, args);
  } catch (const std::exception& e) {
    std::cerr << "klt_bench: " << e.what() << "\n";
    return 2;
  }
  return 0;
}
