// sim_render_bench: renders frames of the ready-made worlds along their free paths and prints the
// per-frame render time (median, p99). With --dump DIR it also writes colour, false-colour depth
// and top-down map PNGs for a look.
//
//   sim_render_bench [--frames N] [--world indoor|sparse|outdoor|road|snow|path|all] [--dump DIR]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <ctime>
#include <string>
#include <vector>

#include "sim/render/preview.hpp"
#include "sim/render/renderer.hpp"
#include "sim/render/scene_builder.hpp"

namespace {

using sim::render::World;

struct Pose2 {
  Eigen::Vector2d xy;
  double yaw;
};

// Pose at arc length s along the (closed or open) free path.
Pose2 along(const World& w, double s) {
  std::vector<Eigen::Vector2d> pts = w.free_path;
  if (w.free_path_closed) pts.push_back(pts.front());
  double total = 0.0;
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) total += (pts[i + 1] - pts[i]).norm();
  s = w.free_path_closed ? std::fmod(s, total) : std::min(s, total);
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const Eigen::Vector2d d = pts[i + 1] - pts[i];
    const double len = d.norm();
    if (s <= len || i + 2 == pts.size()) {
      return {pts[i] + d * (std::min(s, len) / len), std::atan2(d.y(), d.x())};
    }
    s -= len;
  }
  return {pts.front(), 0.0};
}

cv::Mat to_bgr(const api::Image& img) {
  cv::Mat rgb(img.height, img.width, CV_8UC3, const_cast<std::uint8_t*>(img.data->data()), img.step);
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

cv::Mat false_colour(const api::Image& depth, double max_m) {
  cv::Mat d(depth.height, depth.width, CV_16UC1, const_cast<std::uint8_t*>(depth.data->data()), depth.step);
  cv::Mat d8;
  d.convertTo(d8, CV_8U, 255.0 / (max_m * depth.depth_scale));
  cv::Mat colour;
  cv::applyColorMap(d8, colour, cv::COLORMAP_TURBO);
  colour.setTo(cv::Scalar(0, 0, 0), d == 0);
  return colour;
}

// CPU time of this thread (ms): unaffected by other processes competing for the cores.
double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

struct Stats {
  double median_ms, p99_ms, mean_ms;
};

Stats stats(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  double sum = 0.0;
  for (double x : v) sum += x;
  const auto idx = [&](double q) { return v[std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5))]; };
  return {idx(0.5), idx(0.99), sum / v.size()};
}

}  // namespace

int main(int argc, char** argv) {
  int frames = 300;
  std::string which = "indoor";
  std::string dump;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--frames" && i + 1 < argc) frames = std::max(1, std::atoi(argv[++i]));
    else if (a == "--world" && i + 1 < argc) which = argv[++i];
    else if (a == "--dump" && i + 1 < argc) dump = argv[++i];
    else {
      std::fprintf(stderr, "usage: %s [--frames N] [--world indoor|sparse|outdoor|road|snow|path|all] [--dump DIR]\n", argv[0]);
      return 2;
    }
  }
  std::vector<std::string> worlds = {which};
  if (which == "all") worlds = {"indoor", "sparse", "outdoor", "road", "snow", "path"};

  sim::render::RenderOptions options;  // 640 x 480, fx = fy = 525
  sim::render::Renderer renderer(options);
  constexpr double kCameraHeight = 0.30, kTilt = 15.0 * 3.14159265358979 / 180.0;

  for (const std::string& name : worlds) {
    const auto t0 = std::chrono::steady_clock::now();
    World w;
    if (name == "indoor") w = sim::render::make_indoor_world(sim::render::SurfaceStyle::kRegular, 7);
    else if (name == "sparse") w = sim::render::make_indoor_world(sim::render::SurfaceStyle::kSparse, 7);
    else if (name == "outdoor") w = sim::render::make_outdoor_world(7);
    else if (name == "road" || name == "snow") {
      sim::render::RoadWorldOptions ro;
      ro.snowy = name == "snow";
      w = sim::render::make_road_world(7, ro);
      sim::render::add_person(w.scene, sim::render::Motion::constant_velocity({12, -5}, 1.5708, 1.2, api::Time::from_ns(0)), 1);
      sim::render::add_car(w.scene, sim::render::Motion::accelerating({20, 1.75}, 3.14159, 1.5, 8.0, api::Time::from_ns(0)), 2);
      sim::render::add_box_obstacle(w.scene, sim::render::Motion::appearing({9, -0.5}, 0.3, api::Time::from_ns(0)), {0.5, 0.5, 0.4}, 3);
    } else if (name == "path") {
      std::vector<Eigen::Vector2d> path;  // an S-bend, as a recorded trajectory might be
      for (int i = 0; i <= 400; ++i) path.emplace_back(i * 0.1, 2.0 * std::sin(i * 0.1 / 5.0));
      w = sim::render::make_world_around_path(path, sim::render::SurfaceStyle::kRegular, 7);
    } else {
      std::fprintf(stderr, "unknown world '%s'\n", name.c_str());
      return 2;
    }
    const double build_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    double total = 0.0;
    {
      std::vector<Eigen::Vector2d> pts = w.free_path;
      if (w.free_path_closed) pts.push_back(pts.front());
      for (std::size_t i = 0; i + 1 < pts.size(); ++i) total += (pts[i + 1] - pts[i]).norm();
    }
    std::vector<double> ms, cpu_ms;
    std::size_t faces = 0;
    for (int f = 0; f < frames; ++f) {
      const double s = total * f / frames;
      const Pose2 p = along(w, s);
      const api::Time t = api::Time::from_seconds(f / 30.0);
      const auto ground = w.scene.ground_height(p.xy).value_or(0.0);
      const auto T = sim::render::robot_camera_pose(p.xy, p.yaw, kCameraHeight, kTilt, ground);
      const auto r0 = std::chrono::steady_clock::now();
      const double c0 = thread_cpu_ms();
      const auto frame = renderer.render(w.scene, t, T, sim::render::frame_seed(1, f));
      cpu_ms.push_back(thread_cpu_ms() - c0);
      ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - r0).count());
      faces += frame.faces_drawn;
      if (!dump.empty() && (f % std::max(1, frames / 6)) == 0) {
        const std::string base = dump + "/" + name + "_" + std::to_string(f);
        cv::imwrite(base + "_color.png", to_bgr(frame.color));
        cv::imwrite(base + "_depth.png", false_colour(frame.depth, 8.0));
      }
    }
    if (!dump.empty()) {
      const auto view = sim::render::MapView::fit(w.scene.bounds(), name == "indoor" || name == "sparse" || name == "path" ? 40.0 : 4.0, 1.0);
      auto v = view;
      if (v.width > 4000 || v.height > 4000) {
        v = sim::render::MapView::fit(w.scene.bounds(), 4000.0 / std::max(v.width, v.height) * v.px_per_m, 1.0);
      }
      cv::Mat map = to_bgr(sim::render::top_down_map(w.scene, api::Time::from_ns(0), v));
      std::vector<cv::Point> path;
      for (const auto& p : w.free_path) {
        const auto px = v.to_pixel(p);
        path.emplace_back(static_cast<int>(px.x()), static_cast<int>(px.y()));
      }
      cv::polylines(map, std::vector<std::vector<cv::Point>>{path}, w.free_path_closed, cv::Scalar(0, 200, 0), 2);
      cv::imwrite(dump + "/" + name + "_map.png", map);
    }
    const Stats st = stats(ms), cpu = stats(cpu_ms);
    std::printf("%-8s build %6.1f ms, %zu textures, %zu static faces, %.0f faces drawn/frame | "
                "%d frames %dx%d: wall median %.2f p99 %.2f ms; cpu median %.2f p99 %.2f ms\n",
                name.c_str(), build_ms, w.scene.texture_count(), w.scene.static_face_count(),
                static_cast<double>(faces) / frames, frames, options.intrinsics.width,
                options.intrinsics.height, st.median_ms, st.p99_ms, cpu.median_ms, cpu.p99_ms);
  }
  return 0;
}
