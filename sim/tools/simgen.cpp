// simgen: records a simulator scenario as a dataset folder (docs/dataset-format.md).
//
//   simgen --list
//   simgen --scenario NAME --seed N --out DIR [--force] [--preview] [--no-images]
//          [--trajectory TUM_FILE] [--style regular|sparse|outdoor]
//   simgen --preview --out DIR            contact sheets of every scenario, DIR/<name>.png

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "sim/recorder.hpp"
#include "sim/scenario.hpp"
#include "slam/io/text_table.hpp"
#include "slam/io/trajectory.hpp"

namespace {

namespace fs = std::filesystem;

constexpr const char* kUsage =
    "usage: simgen --list\n"
    "       simgen --scenario NAME --seed N --out DIR [--force] [--preview] [--no-images]\n"
    "              [--trajectory TUM_FILE] [--style regular|sparse|outdoor] [--ideal-depth]\n"
    "       simgen --preview --out DIR\n";

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Args {
  bool list = false, force = false, preview = false, images = true, ideal_depth = false;
  std::optional<std::string> scenario, out, trajectory, style;
  std::uint64_t seed = 1;
  bool seed_given = false;
};

std::uint64_t parse_seed(std::string_view text) {
  if (text.empty() || text.size() > 19) throw UsageError("--seed needs a non-negative integer, got '" + std::string(text) + "'");
  std::uint64_t v = 0;
  for (char c : text) {
    if (c < '0' || c > '9') throw UsageError("--seed needs a non-negative integer, got '" + std::string(text) + "'");
    v = v * 10 + static_cast<std::uint64_t>(c - '0');
  }
  return v;
}

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string_view arg = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw UsageError(std::string(arg) + " needs a value");
      return argv[++i];
    };
    if (arg == "--list") a.list = true;
    else if (arg == "--force") a.force = true;
    else if (arg == "--preview") a.preview = true;
    else if (arg == "--no-images") a.images = false;
    else if (arg == "--ideal-depth") a.ideal_depth = true;
    else if (arg == "--scenario") a.scenario = value();
    else if (arg == "--out") a.out = value();
    else if (arg == "--trajectory") a.trajectory = value();
    else if (arg == "--style") a.style = value();
    else if (arg == "--seed") {
      a.seed = parse_seed(value());
      a.seed_given = true;
    } else if (arg == "--help" || arg == "-h") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    } else {
      throw UsageError("unknown argument '" + std::string(arg) + "'");
    }
  }
  if (a.list) return a;
  if (!a.out) throw UsageError("--out DIR is required");
  if (!a.scenario && !a.preview) throw UsageError("--scenario NAME is required");
  if (a.scenario && !a.seed_given) throw UsageError("--seed N is required");
  if (a.scenario && *a.scenario != "follow" && (a.trajectory || a.style)) {
    throw UsageError("--trajectory and --style are for --scenario follow");
  }
  return a;
}

sim::ScenarioOptions scenario_options(const Args& a) {
  sim::ScenarioOptions o;
  o.seed = a.seed;
  if (a.trajectory) {
    slam::io::TrajectoryReadReport report;
    o.follow_trajectory = slam::io::read_tum_trajectory(*a.trajectory, &report);
    if (report.repeated_stamps > 0) {
      std::fprintf(stderr, "simgen: %s: %zu repeated stamps merged\n", a.trajectory->c_str(), report.repeated_stamps);
    }
  }
  if (a.style) o.follow_style = sim::parse_style(*a.style);
  return o;
}

// Refuses an existing non-empty output folder unless forced; checks that its parent is writable.
bool prepare_output(const fs::path& out, bool force) {
  std::error_code ec;
  if (fs::exists(out, ec)) {
    if (!fs::is_directory(out, ec)) throw std::runtime_error(out.string() + " exists and is not a folder");
    if (!fs::is_empty(out, ec) && !force) {
      throw std::runtime_error(out.string() + " exists and is not empty (use --force to replace it)");
    }
    return true;  // replace it at the end
  }
  const fs::path parent = out.has_parent_path() ? out.parent_path() : fs::path(".");
  fs::create_directories(parent, ec);
  if (ec) throw std::runtime_error("cannot create " + parent.string() + ": " + ec.message());
  return false;
}

int run(const Args& a) {
  if (a.list) {
    for (const auto& s : sim::scenario_catalog()) std::printf("%-12s %s\n", s.name.c_str(), s.description.c_str());
    return 0;
  }
  const fs::path out = *a.out;
  if (!a.scenario) {  // contact sheets of every scenario
    fs::create_directories(out);
    for (const auto& info : sim::scenario_catalog()) {
      if (info.name == "follow") continue;
      sim::ScenarioOptions o;
      o.seed = a.seed;
      const sim::Scenario s = sim::make_scenario(info.name, o);
      const fs::path png = out / (info.name + ".png");
      sim::write_contact_sheet(s, png);
      std::printf("%s\n", png.c_str());
    }
    return 0;
  }
  const sim::Scenario scenario = sim::make_scenario(*a.scenario, scenario_options(a));
  sim::RecordOptions ro;
  ro.overwrite = prepare_output(out, a.force);
  ro.images = a.images;
  ro.render.depth_noise = !a.ideal_depth;
  int last_decile = -1;
  ro.progress = [&](double f) {
    const int decile = static_cast<int>(f * 10.0);
    if (decile != last_decile) {
      last_decile = decile;
      std::fprintf(stderr, "\rsimgen: %s %3d%%", scenario.name.c_str(), decile * 10);
    }
  };
  const auto t0 = std::chrono::steady_clock::now();
  const sim::RecordReport r = sim::record_scenario(scenario, out, ro);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::fprintf(stderr, "\n");
  std::printf("%s: %.1f s simulated in %.1f s (%.2fx real time): %zu frames, %zu IMU, %zu wheel "
              "samples, %zu slip intervals, path tracked within %.3f m -> %s\n",
              scenario.name.c_str(), r.sim_duration_s, wall, r.sim_duration_s / wall, r.frames,
              r.imu_samples, r.wheel_samples, r.slip_intervals, r.max_tracking_error_m, out.c_str());
  if (a.preview) {
    const fs::path png = out / "preview.png";
    sim::write_contact_sheet(scenario, png);
    std::printf("%s\n", png.c_str());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(parse(argc, argv));
  } catch (const UsageError& e) {
    std::fprintf(stderr, "simgen: %s\n%s", e.what(), kUsage);
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "simgen: %s\n", e.what());
    return 1;
  }
}
