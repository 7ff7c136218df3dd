// nav_bench: the navigator in closed loop with the simulator over seeded runs of a scenario.
//
//   nav_bench --scenario dyn_person|dyn_car|snow_road|static --runs N --seed S --json OUT.json
//             [--pose gt|odometry] [--render WxH] [--max-start-delay S] [--start-delay S]
//             [--trace FIRST_RUN.csv] [--quiet]
//
// Run i uses seed S + i (world textures, depth noise, and the start delay drawn from it).
// OUT.json holds per run: reached, collided, min_clearance_m, time_s, mean_path_offset_m (and
// more), and their totals, with the planning + control cycle times. See docs/nav.md.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "api/messages_json.hpp"
#include "nav/sim/closed_loop.hpp"

namespace {

[[noreturn]] void usage(const std::string& error) {
  std::cerr << "nav_bench: " << error << "\n"
            << "usage: nav_bench --scenario dyn_person|dyn_car|snow_road|static --runs N --seed S --json OUT.json\n"
            << "                 [--pose gt|odometry] [--render WxH] [--max-start-delay S] [--start-delay S]\n"
            << "                 [--trace FIRST_RUN.csv] [--quiet]\n";
  std::exit(2);
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t i = std::min(v.size() - 1, static_cast<std::size_t>(p / 100.0 * (v.size() - 1) + 0.5));
  return v[i];
}

nlohmann::json timing(const std::vector<double>& v) {
  return {{"count", v.size()},
          {"p50_ms", percentile(v, 50)},
          {"p99_ms", percentile(v, 99)},
          {"max_ms", v.empty() ? 0.0 : *std::max_element(v.begin(), v.end())}};
}

}  // namespace

int main(int argc, char** argv) {
  nav::ClosedLoopOptions options;
  std::string scenario, json_path;
  int runs = -1;
  long long seed = -1;
  bool quiet = false;
  std::string trace_path, dump_path;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage("missing value after " + a);
      return argv[++i];
    };
    try {
      if (a == "--scenario") scenario = value();
      else if (a == "--runs") runs = std::stoi(value());
      else if (a == "--seed") seed = std::stoll(value());
      else if (a == "--json") json_path = value();
      else if (a == "--quiet") quiet = true;
      else if (a == "--trace") trace_path = value();
      else if (a == "--dump-grid") dump_path = value();
      else if (a == "--dump-grid-at") options.grid_dump_time_s = std::stod(value());
      else if (a == "--start-delay") options.start_delay_s = std::stod(value());
      else if (a == "--max-start-delay") options.max_start_delay_s = std::stod(value());
      else if (a == "--pose") {
        const std::string p = value();
        if (p == "gt") options.pose = nav::PoseSource::kGroundTruth;
        else if (p == "odometry") options.pose = nav::PoseSource::kWheelOdometry;
        else usage("--pose takes gt or odometry");
      } else if (a == "--render") {
        const std::string r = value();
        const auto x = r.find('x');
        if (x == std::string::npos) usage("--render takes WxH, e.g. 320x240");
        options.render_width = std::stoi(r.substr(0, x));
        options.render_height = std::stoi(r.substr(x + 1));
      } else {
        usage("unknown argument " + a);
      }
    } catch (const std::logic_error&) {
      usage("bad value for " + a);
    }
  }
  if (scenario.empty() || runs < 1 || seed < 0 || json_path.empty()) {
    usage("--scenario, --runs (>= 1), --seed (>= 0) and --json are required");
  }
  if (options.render_width < 16 || options.render_height < 16 || options.render_width > 1280 ||
      options.render_height > 960) {
    usage("--render between 16x16 and 1280x960");
  }
  options.scenario = scenario;
  try {
    (void)nav::default_goals(scenario);
  } catch (const std::invalid_argument& e) {
    usage(e.what());
  }

  nlohmann::json out;
  out["scenario"] = scenario;
  out["seed"] = seed;
  out["pose_source"] = options.pose == nav::PoseSource::kGroundTruth ? "ground_truth" : "wheel_odometry";
  out["depth"] = {{"width", options.render_width}, {"height", options.render_height}, {"rate_hz", options.depth_rate_hz}};
  out["control_rate_hz"] = options.control_rate_hz;
  nlohmann::json goals = nlohmann::json::array();
  for (const auto& g : nav::default_goals(scenario)) goals.push_back({{"x_m", g.x_m}, {"y_m", g.y_m}});
  out["goals"] = goals;
  nlohmann::json per_run = nlohmann::json::array();
  int reached = 0, collided = 0;
  double min_clearance = 1e9, time_sum = 0.0, offset_sum = 0.0, offset_max = 0.0, initial_sum = 0.0;
  std::vector<double> step_all, depth_all, cycle_all, step_cpu, depth_cpu, cycle_cpu;
  for (int i = 0; i < runs; ++i) {
    options.seed = static_cast<std::uint64_t>(seed) + static_cast<std::uint64_t>(i);
    const nav::ClosedLoopResult r = nav::run_closed_loop(options);
    if (!trace_path.empty() && i == 0) {  // the first run's ticks as CSV
      std::ofstream tf(trace_path);
      tf << "t_s,x_m,y_m,yaw_rad,v_mps,omega_radps,safe,moving_tracks,path_offset_m,dynamic_clearance_m,"
            "planner_clearance_m,replanned,step_ms,step_cpu_ms\n";
      for (const auto& k : r.trace) {
        tf << k.t_s << ',' << k.x_m << ',' << k.y_m << ',' << k.yaw_rad << ',' << k.v_mps << ',' << k.omega_radps
           << ',' << k.safe << ',' << k.moving_tracks << ',' << k.path_offset_m << ',' << k.dynamic_clearance_m << ','
           << k.planner_clearance_m << ',' << k.replanned << ',' << k.step_ms << ',' << k.step_cpu_ms << '\n';
      }
    }
    if (!dump_path.empty() && i == 0 && r.grid_dump.width > 0) {  // PGM: white free, black occupied, grey unknown
      std::ofstream pf(dump_path, std::ios::binary);
      const auto& g = r.grid_dump;
      pf << "P5\n" << g.width << ' ' << g.height << "\n255\n";
      for (int y = g.height - 1; y >= 0; --y) {
        for (int x = 0; x < g.width; ++x) {
          const int c = g.cells[static_cast<std::size_t>(y * g.width + x)];
          pf.put(static_cast<char>(c < 0 ? 128 : 255 - c * 255 / 100));
        }
      }
      std::printf("grid at %.1f s: origin (%.2f, %.2f), %d x %d -> %s\n", options.grid_dump_time_s, g.origin_x_m,
                  g.origin_y_m, g.width, g.height, dump_path.c_str());
    }
    reached += r.reached;
    collided += r.collided;
    min_clearance = std::min(min_clearance, r.min_clearance_m);
    time_sum += r.time_s;
    offset_sum += r.mean_path_offset_m;
    offset_max = std::max(offset_max, r.max_path_offset_m);
    initial_sum += r.mean_initial_plan_offset_m;
    step_all.insert(step_all.end(), r.step_ms.begin(), r.step_ms.end());
    depth_all.insert(depth_all.end(), r.depth_ms.begin(), r.depth_ms.end());
    cycle_all.insert(cycle_all.end(), r.cycle_ms.begin(), r.cycle_ms.end());
    step_cpu.insert(step_cpu.end(), r.step_cpu_ms.begin(), r.step_cpu_ms.end());
    depth_cpu.insert(depth_cpu.end(), r.depth_cpu_ms.begin(), r.depth_cpu_ms.end());
    cycle_cpu.insert(cycle_cpu.end(), r.cycle_cpu_ms.begin(), r.cycle_cpu_ms.end());
    nlohmann::json gj = nlohmann::json::array();
    std::string why;
    for (const auto& g : r.goals) {
      gj.push_back({{"x_m", g.goal.x_m}, {"y_m", g.goal.y_m}, {"state", api::to_string(g.state)},
                    {"reason", g.reason}, {"end_time_s", g.end_time_s}});
      if (!g.reason.empty()) why = g.reason;
    }
    per_run.push_back({{"seed", r.seed},
                       {"start_delay_s", r.start_delay_s},
                       {"reached", r.reached},
                       {"collided", r.collided},
                       {"first_collision_s", r.first_collision_s},
                       {"min_clearance_m", r.min_clearance_m},
                       {"time_s", r.time_s},
                       {"mean_path_offset_m", r.mean_path_offset_m},
                       {"max_path_offset_m", r.max_path_offset_m},
                       {"mean_initial_plan_offset_m", r.mean_initial_plan_offset_m},
                       {"min_dynamic_clearance_m", std::isfinite(r.min_dynamic_clearance_m) ? nlohmann::json(r.min_dynamic_clearance_m) : nlohmann::json()},
                       {"pose_error_end_m", r.pose_error_end_m},
                       {"frames", r.frames},
                       {"goals", gj},
                       {"step_ms", timing(r.step_ms)},
                       {"depth_ms", timing(r.depth_ms)}});
    if (!quiet) {
      std::printf("%s seed %llu delay %.2f s: %s%s, min clearance %.3f m, time %.1f s, offset mean %.3f max %.3f m, "
                  "step p99 %.2f ms%s%s\n",
                  scenario.c_str(), static_cast<unsigned long long>(r.seed), r.start_delay_s,
                  r.reached ? "reached" : "NOT reached", r.collided ? ", COLLIDED" : "", r.min_clearance_m, r.time_s,
                  r.mean_path_offset_m, r.max_path_offset_m, percentile(r.step_ms, 99), why.empty() ? "" : ": ",
                  why.c_str());
      std::fflush(stdout);
    }
  }
  out["runs"] = per_run;
  out["totals"] = {{"runs", runs},
                   {"reached", reached},
                   {"collided", collided},
                   {"min_clearance_m", min_clearance},
                   {"mean_time_s", time_sum / runs},
                   {"mean_path_offset_m", offset_sum / runs},
                   {"max_path_offset_m", offset_max},
                   {"mean_initial_plan_offset_m", initial_sum / runs},
                   {"step_ms", timing(step_all)},
                   {"depth_ms", timing(depth_all)},
                   {"cycle_ms", timing(cycle_all)},
                   {"step_cpu_ms", timing(step_cpu)},
                   {"depth_cpu_ms", timing(depth_cpu)},
                   {"cycle_cpu_ms", timing(cycle_cpu)}};
  std::ofstream f(json_path);
  if (!f) {
    std::cerr << "nav_bench: cannot write " << json_path << "\n";
    return 1;
  }
  f << out.dump(2) << "\n";
  std::printf("%s: %d/%d reached, %d collided, min clearance %.3f m, mean offset %.4f m; p99 wall: step %.2f, "
              "depth %.2f, cycle %.2f ms; p99 CPU: step %.2f, depth %.2f, cycle %.2f ms\n",
              scenario.c_str(), reached, runs, collided, min_clearance, offset_sum / runs, percentile(step_all, 99),
              percentile(depth_all, 99), percentile(cycle_all, 99), percentile(step_cpu, 99), percentile(depth_cpu, 99),
              percentile(cycle_cpu, 99));
  return 0;
}
