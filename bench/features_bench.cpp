// Point and line features on recorded frames: times each stage of slam_features per frame at
// the dataset's resolution and prints median / p90 / p99 (ms) and feature counts.
//
//   features_bench DATASET... [--frames N] [--stride K] [--line-scale S] [--lbd-scale S]
//                  [--lbd-band W] [--max-lines M] [--repeat R] [--wall]
//
// N consecutive frames (default 200, every K-th, default 1) are taken from the middle of each
// dataset's rgb.txt (with the depth.txt frame of the same index for back-projection), decoded
// up front, then processed in order R times (default 1), one thread. Times are the thread's
// CPU time (CLOCK_THREAD_CPUTIME_ID), which a shared, loaded machine inflates far less than
// wall time; --wall reports wall-clock time instead. Stages: gray (to_gray), orb
// (OrbExtractor::extract), grid (KeypointGrid::build), match_bf (match_features against the
// previous frame, 1000 x 1000), match_proj (match_by_projection of the previous frame's keypoints
// at their own positions), fld (LineExtractor::detect), lines (LineExtractor::extract: FLD + LBD),
// lbd (lines - fld of the same frame), backproject (backproject_line of every segment),
// match_lines. Exit status 0, or 2 on bad usage or unreadable input.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "slam/features/gray_image.hpp"
#include "slam/features/lines.hpp"
#include "slam/features/matching.hpp"
#include "slam/features/orb.hpp"
#include "slam/io/calibration_file.hpp"
#include "slam/io/images.hpp"

namespace {

using Clock = std::chrono::steady_clock;
namespace sf = slam::features;

std::vector<std::string> list_files(const std::filesystem::path& index) {
  std::ifstream in(index);
  if (!in) throw std::runtime_error("cannot read " + index.string());
  std::vector<std::string> files;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    std::string t, f;
    if (ss >> t >> f) files.push_back(f);
  }
  return files;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = p * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(pos);
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

struct Stats {
  std::map<std::string, std::vector<double>> ms;
  std::map<std::string, std::vector<double>> counts;
};

bool g_wall = false;

// Now in ms: the thread's CPU time, or the wall clock with --wall.
double now_ms() {
  if (g_wall) {
    return std::chrono::duration<double, std::milli>(Clock::now().time_since_epoch()).count();
  }
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

double since_ms(double t0) { return now_ms() - t0; }

void print(const std::string& name, const Stats& s, int width, int height) {
  std::printf("\n%s (%dx%d, %zu frames, %s ms)\n", name.c_str(), width, height,
              s.ms.count("orb") ? s.ms.at("orb").size() : 0u, g_wall ? "wall" : "thread CPU");
  std::printf("  %-12s %8s %8s %8s %8s\n", "stage", "median", "p90", "p99", "max");
  const char* order[] = {"gray",  "orb", "grid",        "match_bf",    "match_proj", "fld",
                         "lines", "lbd", "backproject", "match_lines", "orb+lines"};
  for (const char* k : order) {
    if (!s.ms.count(k)) continue;
    const auto& v = s.ms.at(k);
    std::printf("  %-12s %8.2f %8.2f %8.2f %8.2f\n", k, percentile(v, 0.5), percentile(v, 0.9),
                percentile(v, 0.99), percentile(v, 1.0));
  }
  std::printf("  %-12s %8s %8s %8s\n", "count", "median", "min", "max");
  for (const auto& [k, v] : s.counts) {
    std::printf("  %-12s %8.0f %8.0f %8.0f\n", k.c_str(), percentile(v, 0.5), percentile(v, 0.0),
                percentile(v, 1.0));
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> datasets;
  int frames = 200;
  int repeat = 1;
  int stride = 1;
  slam::features::LineOptions line_options;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--frames") {
      frames = std::atoi(next().c_str());
    } else if (a == "--stride") {
      stride = std::atoi(next().c_str());
    } else if (a == "--wall") {
      g_wall = true;
    } else if (a == "--repeat") {
      repeat = std::atoi(next().c_str());
    } else if (a == "--line-scale") {
      line_options.detection_scale = std::strtof(next().c_str(), nullptr);
    } else if (a == "--lbd-scale") {
      line_options.descriptor_scale = std::strtof(next().c_str(), nullptr);
    } else if (a == "--lbd-band") {
      line_options.lbd_band_width_px = std::atoi(next().c_str());
    } else if (a == "--max-lines") {
      line_options.max_lines = std::atoi(next().c_str());
    } else if (a.starts_with("--")) {
      std::fprintf(stderr,
                   "usage: features_bench DATASET... [--frames N] [--stride K] [--line-scale S] "
                   "[--lbd-scale S] [--lbd-band W] [--max-lines M] [--repeat R] [--wall]\n");
      return 2;
    } else {
      datasets.push_back(a);
    }
  }
  if (datasets.empty() || frames < 2 || repeat < 1 || stride < 1) {
    std::fprintf(stderr,
                 "usage: features_bench DATASET... [--frames N] [--stride K] [--line-scale S] "
                 "[--lbd-scale S] [--lbd-band W] [--max-lines M] [--repeat R] [--wall]\n");
    return 2;
  }
  Stats all;
  try {
    for (const auto& dir : datasets) {
      const std::filesystem::path root(dir);
      const auto calib = slam::io::read_calibration_json(root / "calibration.json");
      const auto rgb = list_files(root / "rgb.txt");
      const auto depth = list_files(root / "depth.txt");
      const std::size_t n = std::min(rgb.size(), depth.size());
      if (n < 2) throw std::runtime_error(dir + ": fewer than 2 frames");
      std::vector<api::Image> colors, depths;
      const std::size_t span = static_cast<std::size_t>(frames - 1) * stride + 1;
      const std::size_t first = n > span ? (n - span) / 2 : 0;
      for (std::size_t idx = first; idx < n && colors.size() < static_cast<std::size_t>(frames);
           idx += stride) {
        colors.push_back(slam::io::read_color_image(root / rgb[idx]));
        depths.push_back(slam::io::read_depth_png(root / depth[idx], calib.depth_scale));
      }
      sf::OrbExtractor orb;
      sf::LineExtractor lines(line_options);
      sf::GrayImage gray;
      sf::OrbFeatures cur, prev;
      sf::LineFeatures lcur, lprev;
      sf::KeypointGrid grid;
      Stats s;
      for (int r = 0; r < repeat; ++r) {
        prev.clear();
        lprev.clear();
        for (std::size_t k = 0; k < colors.size(); ++k) {
          double t0 = now_ms();
          sf::to_gray(colors[k], &gray);
          s.ms["gray"].push_back(since_ms(t0));
          t0 = now_ms();
          orb.extract(gray, &cur);
          const double orb_ms = since_ms(t0);
          s.ms["orb"].push_back(orb_ms);
          t0 = now_ms();
          grid.build(cur.keypoints, gray.width, gray.height);
          s.ms["grid"].push_back(since_ms(t0));
          if (!prev.keypoints.empty()) {
            t0 = now_ms();
            const auto m = sf::match_features(prev, cur);
            s.ms["match_bf"].push_back(since_ms(t0));
            s.counts["bf_matches"].push_back(static_cast<double>(m.size()));
            std::vector<sf::ProjectionQuery> q(prev.size());
            for (std::size_t i = 0; i < prev.size(); ++i) {
              q[i].uv = prev.keypoints[i].uv;
              q[i].descriptor = prev.descriptors[i];
              q[i].predicted_octave = prev.keypoints[i].octave;
            }
            t0 = now_ms();
            const auto pm = sf::match_by_projection(q, cur, grid, orb.pyramid());
            s.ms["match_proj"].push_back(since_ms(t0));
            s.counts["proj_matches"].push_back(static_cast<double>(
                std::count_if(pm.begin(), pm.end(), [](int x) { return x >= 0; })));
          }
          t0 = now_ms();
          const auto segs = lines.detect(gray);
          const double fld_ms = since_ms(t0);
          s.ms["fld"].push_back(fld_ms);
          t0 = now_ms();
          lines.extract(gray, &lcur);
          const double lines_ms = since_ms(t0);
          s.ms["lines"].push_back(lines_ms);
          s.ms["lbd"].push_back(std::max(lines_ms - fld_ms, 0.0));
          s.ms["orb+lines"].push_back(orb_ms + lines_ms);
          t0 = now_ms();
          int back = 0;
          for (const auto& seg : lcur.segments) {
            back += sf::backproject_line(seg, depths[k], calib.camera).has_value() ? 1 : 0;
          }
          s.ms["backproject"].push_back(since_ms(t0));
          if (!lprev.segments.empty()) {
            t0 = now_ms();
            const auto lm = sf::match_lines(lprev, lcur);
            s.ms["match_lines"].push_back(since_ms(t0));
            s.counts["line_matches"].push_back(static_cast<double>(lm.size()));
          }
          s.counts["keypoints"].push_back(static_cast<double>(cur.size()));
          s.counts["lines"].push_back(static_cast<double>(lcur.size()));
          s.counts["lines_3d"].push_back(back);
          std::swap(prev, cur);
          std::swap(lprev, lcur);
        }
      }
      print(dir, s, colors[0].width, colors[0].height);
      for (auto& [k, v] : s.ms) all.ms[k].insert(all.ms[k].end(), v.begin(), v.end());
      for (auto& [k, v] : s.counts) all.counts[k].insert(all.counts[k].end(), v.begin(), v.end());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "features_bench: %s\n", e.what());
    return 2;
  }
  if (datasets.size() > 1) print("all", all, 0, 0);
  return 0;
}
