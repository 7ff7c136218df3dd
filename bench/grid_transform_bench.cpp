// grid_transform_bench: what a loop correction costs the navigator's grid
// (nav::OccupancyGrid::transform, docs/nav.md "Loop corrections"): the default 60 x 60 m grid at
// 5 cm with a seen area of S x S metres, moved by a small rigid motion, timed over N runs.
//
// usage: grid_transform_bench [--seen-m S] [--runs N]   (defaults 20, 20)

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "nav/occupancy_grid.hpp"

int main(int argc, char** argv) {
  double seen_m = 20.0;
  int runs = 20;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if ((a == "--seen-m" || a == "--runs") && i + 1 < argc) {
      const double v = std::atof(argv[++i]);
      if (a == "--seen-m") seen_m = v;
      else runs = static_cast<int>(v);
    } else {
      std::fprintf(stderr, "usage: grid_transform_bench [--seen-m S] [--runs N]\n");
      return 2;
    }
  }
  if (!(seen_m > 0.0 && seen_m <= 60.0) || runs < 1) {
    std::fprintf(stderr, "grid_transform_bench: --seen-m in (0, 60], --runs >= 1\n");
    return 2;
  }
  nav::OccupancyGrid grid{nav::GridOptions{}};
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> value(-2.0f, 3.5f);
  const nav::Cell lo = grid.cell_of(Eigen::Vector2d::Constant(-0.5 * seen_m));
  const nav::Cell hi = grid.cell_of(Eigen::Vector2d::Constant(0.5 * seen_m));
  for (int y = lo.y; y < hi.y; ++y) {
    for (int x = lo.x; x < hi.x; ++x) grid.set_log_odds({x, y}, value(rng));
  }
  // A loop's size of correction: 3 cm and 4 mrad, alternating so the seen area stays in place.
  Eigen::Isometry2d T = Eigen::Isometry2d::Identity();
  T.linear() = Eigen::Rotation2Dd(0.004).toRotationMatrix();
  T.translation() = Eigen::Vector2d(0.03, -0.02);
  std::vector<double> ms;
  for (int r = 0; r < runs; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    grid.transform(r % 2 == 0 ? T : T.inverse());
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  std::printf("grid %d x %d cells at %.2f m, seen %.0f x %.0f m (%d x %d cells): transform median %.2f ms, max %.2f ms "
              "over %d runs\n",
              grid.width(), grid.height(), grid.resolution(), seen_m, seen_m, hi.x - lo.x, hi.y - lo.y,
              ms[ms.size() / 2], ms.back(), runs);
  return 0;
}
