// Plane extraction and Manhattan frame on recorded datasets (slam/planes): runs
// slam::planes::PlaneExtractor on evenly spaced depth frames of each dataset (PNG decoding is not
// timed) and prints the per-frame extraction time (median, p90, p99, max), the plane counts and
// inlier coverage, the floor's accuracy against the ground truth (the simulator's floor is the
// world plane z = 0 where flat), and the Manhattan frame from the frame's 3D lines (FLD + depth
// back-projection from slam_features) and plane normals: how often one is found, its time, and
// its angle to the world's axes (the simulated rooms are axis-aligned).
//
//   planes_bench DATASET... [--frames N] [--downsample 1|2] [--png OUT.png] [--png-frame K]
//
// --png writes a label visualization (planes coloured over the grey image) of the K-th sampled
// frame of the first dataset (default: the sampled frame with the most planes).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "slam/features/gray_image.hpp"
#include "slam/features/lines.hpp"
#include "slam/io/calibration_file.hpp"
#include "slam/io/images.hpp"
#include "slam/io/trajectory.hpp"
#include "slam/planes/manhattan.hpp"
#include "slam/planes/plane_extractor.hpp"

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(
      std::min<double>(static_cast<double>(v.size() - 1), std::floor(p * (v.size() - 1) + 0.5)));
  return v[i];
}

// CPU time of the calling thread (ms): on this shared machine, wall-clock time also counts the
// time the thread waited for a core.
double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

struct IndexEntry {
  api::Time t;
  std::string file;
};

std::vector<IndexEntry> read_index(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path.string());
  std::vector<IndexEntry> out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    std::string t, f;
    ss >> t >> f;
    out.push_back({api::Time::parse_seconds(t), f});
  }
  return out;
}

// Ground-truth rotation R_world_camera at t (nearest pose; ground truth is at 100 Hz).
std::optional<Eigen::Matrix3d> rotation_at(const std::vector<api::StampedPose>& gt, api::Time t,
                                           Eigen::Vector3d* position) {
  if (gt.empty()) return std::nullopt;
  auto it = std::lower_bound(gt.begin(), gt.end(), t,
                             [](const api::StampedPose& p, api::Time s) { return p.t < s; });
  if (it == gt.end()) --it;
  if (it != gt.begin() && std::abs(api::seconds_between(t, (it - 1)->t)) <
                              std::abs(api::seconds_between(it->t, t)))
    --it;
  if (std::abs(api::seconds_between(it->t, t)) > 0.006) return std::nullopt;
  *position = it->p;
  return Eigen::Quaterniond(it->q_xyzw[3], it->q_xyzw[0], it->q_xyzw[1], it->q_xyzw[2])
      .normalized()
      .toRotationMatrix();
}

cv::Mat visualize(const api::Image& color, const slam::planes::PlaneExtractionResult& r) {
  cv::Mat bgr(color.height, color.width, CV_8UC3, const_cast<std::uint8_t*>(color.data->data()),
              color.step);
  cv::Mat gray, out;
  cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  cv::cvtColor(gray, out, cv::COLOR_GRAY2BGR);
  static const cv::Vec3b palette[] = {{60, 60, 230},  {60, 200, 60},  {230, 120, 40},
                                      {40, 200, 230}, {200, 60, 200}, {230, 230, 60},
                                      {120, 60, 160}, {60, 140, 255}};
  const int s = r.label_downsample;
  for (int v = 0; v < out.rows; ++v) {
    for (int u = 0; u < out.cols; ++u) {
      const int lv = std::min(v / s, r.labels.height - 1), lu = std::min(u / s, r.labels.width - 1);
      const int lab = (*r.labels.data)[lv * r.labels.step + lu];
      if (lab == 0) continue;
      const cv::Vec3b c = palette[(lab - 1) % 8];
      cv::Vec3b& px = out.at<cv::Vec3b>(v, u);
      for (int k = 0; k < 3; ++k) px[k] = static_cast<std::uint8_t>(0.45 * px[k] + 0.55 * c[k]);
    }
  }
  for (const auto& p : r.planes) {
    if (p.label > 8) break;
    char text[96];
    std::snprintf(text, sizeof text, "%d: n=(%.2f,%.2f,%.2f) d=%.2fm", p.label, p.normal.x(),
                  p.normal.y(), p.normal.z(), p.d_m);
    cv::putText(out, text, cv::Point(8, 18 + 18 * (p.label - 1)), cv::FONT_HERSHEY_SIMPLEX, 0.5,
                cv::Scalar(255, 255, 255), 2);
    cv::putText(out, text, cv::Point(8, 18 + 18 * (p.label - 1)), cv::FONT_HERSHEY_SIMPLEX, 0.5,
                cv::Scalar(palette[(p.label - 1) % 8]), 1);
  }
  return out;
}

struct Args {
  std::vector<std::string> datasets;
  int frames = 200;
  int downsample = 2;
  std::string png;
  int png_frame = -1;
};

}  // namespace

int main(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw std::runtime_error(s + " needs a value");
      return argv[++i];
    };
    if (s == "--frames") a.frames = std::stoi(next());
    else if (s == "--downsample") a.downsample = std::stoi(next());
    else if (s == "--png") a.png = next();
    else if (s == "--png-frame") a.png_frame = std::stoi(next());
    else if (s.rfind("--", 0) == 0) {
      std::cerr << "unknown option " << s << "\n";
      return 2;
    } else a.datasets.push_back(s);
  }
  if (a.datasets.empty()) {
    std::cerr << "usage: planes_bench DATASET... [--frames N] [--downsample 1|2] [--png OUT.png] "
                 "[--png-frame K]\n";
    return 2;
  }
  bool first_dataset = true;
  for (const std::string& ds : a.datasets) {
    const fs::path dir(ds);
    const api::Calibration calib = slam::io::read_calibration_json(dir / "calibration.json");
    const auto depth_index = read_index(dir / "depth.txt");
    const auto rgb_index = read_index(dir / "rgb.txt");
    std::vector<api::StampedPose> gt;
    if (fs::exists(dir / "groundtruth.txt")) gt = slam::io::read_tum_trajectory(dir / "groundtruth.txt");
    slam::planes::PlaneExtractionOptions opt;
    opt.downsample = a.downsample;
    slam::planes::PlaneExtractor extractor(opt, calib.camera);
    slam::features::LineOptions lopt;
    lopt.max_lines = 150;
    slam::features::LineExtractor lines(lopt);

    const int n_frames = std::min<int>(a.frames, static_cast<int>(depth_index.size()));
    std::vector<double> t_planes, cpu_planes, cpu_mf, t_mf, t_lines, coverage, n_planes, floor_err_deg, floor_h_err,
        mf_err_deg, n_lines3d;
    int frames_with_floor = 0, frames_with_mf = 0, frames_with_gt = 0, mf_three = 0;
    int best_frame = -1, best_count = -1;
    slam::planes::PlaneExtractionResult png_result;
    api::Image png_color;
    for (int f = 0; f < n_frames; ++f) {
      const std::size_t idx = static_cast<std::size_t>(f) * depth_index.size() / n_frames;
      const api::Image depth =
          slam::io::read_depth_png(dir / depth_index[idx].file, calib.depth_scale);
      auto t0 = Clock::now();
      const double c0 = thread_cpu_ms();
      auto r = extractor.extract(depth);
      cpu_planes.push_back(thread_cpu_ms() - c0);
      t_planes.push_back(ms_since(t0));
      if (r.status != slam::planes::PlaneExtractionStatus::kOk) {
        std::cerr << depth_index[idx].file << ": " << r.message << "\n";
        continue;
      }
      int inliers = 0;
      for (const auto& p : r.planes) inliers += p.inlier_count;
      coverage.push_back(100.0 * inliers / (r.labels.width * r.labels.height));
      n_planes.push_back(static_cast<double>(r.planes.size()));

      // 3D lines for the Manhattan frame (the colour frame with the same stamp).
      std::vector<slam::planes::WeightedDirection> line_dirs;
      api::Image color;
      if (idx < rgb_index.size() && rgb_index[idx].t == depth_index[idx].t) {
        color = slam::io::read_color_image(dir / rgb_index[idx].file);
        auto t1 = Clock::now();
        const auto segs = lines.detect(slam::features::to_gray(color));
        for (const auto& sgm : segs) {
          const auto l3 = slam::features::backproject_line(sgm, depth, calib.camera);
          if (l3 && l3->length_m() > 0.1) line_dirs.push_back({l3->direction(), l3->length_m()});
        }
        t_lines.push_back(ms_since(t1));
        n_lines3d.push_back(static_cast<double>(line_dirs.size()));
      }
      const auto normals = slam::planes::plane_normal_directions(r.planes);
      auto t2 = Clock::now();
      const double c2 = thread_cpu_ms();
      const auto mf = slam::planes::estimate_manhattan_frame(line_dirs, normals);
      cpu_mf.push_back(thread_cpu_ms() - c2);
      t_mf.push_back(ms_since(t2));

      Eigen::Vector3d p_wc;
      const auto R_wc = rotation_at(gt, depth_index[idx].t, &p_wc);
      if (R_wc) {
        ++frames_with_gt;
        // Floor: the plane whose world normal is nearest to +z.
        double best = 1e9;
        const slam::planes::Plane* floor = nullptr;
        for (const auto& p : r.planes) {
          const double ang = std::acos(std::clamp((*R_wc * p.normal).z(), -1.0, 1.0));
          if (ang < best) {
            best = ang;
            floor = &p;
          }
        }
        if (floor && best < 10.0 * M_PI / 180.0) {
          ++frames_with_floor;
          floor_err_deg.push_back(best * 180.0 / M_PI);
          // World offset: d_w = d_c - n_w . p_wc; the floor z = 0 has d_w = 0.
          const double d_w = floor->d_m - (*R_wc * floor->normal).dot(p_wc);
          floor_h_err.push_back(std::abs(d_w) * 100.0);
        }
        if (mf) {
          const Eigen::Matrix3d R_wm = *R_wc * mf->R_camera_manhattan;
          const Eigen::Matrix3d R_aligned =
              slam::planes::closest_axis_relabelling(R_wm, Eigen::Matrix3d::Identity());
          mf_err_deg.push_back(slam::planes::rotation_angle_rad(R_aligned,
                                                                Eigen::Matrix3d::Identity()) *
                               180.0 / M_PI);
        }
      }
      if (mf) {
        ++frames_with_mf;
        if (mf->supported_axes == 3) ++mf_three;
      }
      if (first_dataset && !a.png.empty() && !color.empty()) {
        const bool chosen = a.png_frame >= 0 ? f == a.png_frame
                                             : static_cast<int>(r.planes.size()) > best_count;
        if (chosen) {
          best_count = static_cast<int>(r.planes.size());
          best_frame = f;
          png_result = r;
          png_color = color;
        }
      }
    }
    auto line3 = [](const char* what, const std::vector<double>& v, const char* unit) {
      std::printf("  %-34s median %7.2f  p90 %7.2f  p99 %7.2f  max %7.2f %s  (n=%zu)\n", what,
                  percentile(v, 0.5), percentile(v, 0.9), percentile(v, 0.99),
                  v.empty() ? NAN : *std::max_element(v.begin(), v.end()), unit, v.size());
    };
    std::printf("%s: %d frames of %zu, %dx%d, downsample %d, block %d px\n", ds.c_str(), n_frames,
                depth_index.size(), calib.camera.width, calib.camera.height, opt.downsample,
                opt.block_size_px);
    line3("plane extraction, wall clock", t_planes, "ms");
    line3("plane extraction, thread CPU", cpu_planes, "ms");
    line3("planes per frame", n_planes, "");
    line3("inlier coverage", coverage, "% of px");
    std::printf("  floor found (normal < 10 deg of vertical): %d / %d frames with ground truth\n",
                frames_with_floor, frames_with_gt);
    line3("floor normal error", floor_err_deg, "deg");
    line3("floor offset error", floor_h_err, "cm");
    line3("3D lines (FLD + depth) per frame", n_lines3d, "");
    line3("line detection + back-projection", t_lines, "ms (slam_features)");
    line3("Manhattan frame, wall clock", t_mf, "ms");
    line3("Manhattan frame, thread CPU", cpu_mf, "ms");
    std::printf("  Manhattan frame found: %d / %d frames (3 supported axes: %d)\n", frames_with_mf,
                n_frames, mf_three);
    line3("Manhattan frame vs world axes", mf_err_deg, "deg");
    if (first_dataset && !a.png.empty() && best_frame >= 0) {
      cv::imwrite(a.png, visualize(png_color, png_result));
      std::printf("  wrote %s (sampled frame %d, %zu planes)\n", a.png.c_str(), best_frame,
                  png_result.planes.size());
    }
    first_dataset = false;
  }
  return 0;
}
