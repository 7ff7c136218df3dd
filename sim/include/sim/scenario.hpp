#pragma once
/// @file
/// The named scenarios of the simulator, after the paper's data packages: a world, a timed path
/// for the robot, slips, friction, moving obstacles. See docs/simulator.md for each one.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "api/samples.hpp"
#include "sim/path.hpp"
#include "sim/render/scene_builder.hpp"
#include "sim/world.hpp"

namespace sim {

/// Name and one-line description of a scenario.
struct ScenarioInfo {
  std::string name;
  std::string description;
};

/// The scenarios simgen knows, in the order `simgen --list` prints them.
const std::vector<ScenarioInfo>& scenario_catalog();

struct ScenarioOptions {
  std::uint64_t seed = 1;
  /// For `follow`: the body trajectory to drive (TUM poses; its planar part is used).
  std::vector<api::StampedPose> follow_trajectory;
  /// For `follow`: the surface style of the world generated around the path.
  render::SurfaceStyle follow_style = render::SurfaceStyle::kRegular;
};

/// Everything needed to run one scenario.
struct Scenario {
  std::string name;
  std::string description;
  std::shared_ptr<const render::World> world;  ///< scene, free path, start
  std::vector<PlanarPose> path;                ///< the robot's timed reference path (t from 0)
  WorldOptions world_options;                  ///< slips, friction, floor height, seed
  double duration_s = 0.0;                     ///< how long to run (s)
  double preview_time_s = -1.0;  ///< the contact sheet's frame time (s); < 0: mid-run
};

/// Builds a scenario. Throws std::invalid_argument for an unknown name (the message lists the
/// known ones) or, for `follow`, a missing or too short trajectory.
Scenario make_scenario(std::string_view name, const ScenarioOptions& options);

/// Parses "regular", "sparse" or "outdoor"; throws std::invalid_argument otherwise.
render::SurfaceStyle parse_style(std::string_view text);

}  // namespace sim
