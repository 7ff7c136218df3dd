#pragma once
/// @file
/// The navigator driving the simulated robot in closed loop, headless: the sim world steps at
/// 1 kHz; at each 10 Hz control tick the depth frames that fell due are rendered (sim_render,
/// reduced resolution for speed) and integrated, the pose is given to the navigator and its
/// command becomes the wheel rates. Collisions and clearance are checked at 100 Hz against the
/// simulator's obstacle footprints (static and moving) with the robot's rectangular footprint.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "api/messages.hpp"
#include "nav/navigator.hpp"

namespace nav {

/// Which pose the navigator is given.
enum class PoseSource : std::uint8_t {
  kGroundTruth,    ///< the simulator's true body pose
  kWheelOdometry,  ///< slam_odometry's wheel + gyro dead reckoning from the start pose
};

struct ClosedLoopOptions {
  /// dyn_person, dyn_car, snow_road (the simulator's scenarios) or static (the road world of the
  /// dynamic scenes without any moving obstacle).
  std::string scenario = "dyn_person";
  std::uint64_t seed = 1;             ///< world textures, depth noise and the start delay
  std::vector<Goal> goals;            ///< empty: default_goals(scenario)
  /// Sim time before the first goal is sent (s); < 0: drawn from the seed, uniform in
  /// [0, max_start_delay_s], so that runs meet the moving obstacles at different moments.
  double start_delay_s = -1.0;
  double max_start_delay_s = 4.0;
  double control_rate_hz = 10.0;      ///< navigator step rate (Hz)
  double depth_rate_hz = 10.0;        ///< rendered depth frames (Hz)
  int render_width = 320;             ///< depth image size (px); the default camera scaled
  int render_height = 240;
  double time_limit_s = 0.0;          ///< 0: 30 s + the goals' straight-line distance / 0.3 m/s
  PoseSource pose = PoseSource::kGroundTruth;
  /// Navigator options; the grid bounds, pixel stride and robot radius are set for the scenario
  /// unless keep_nav_options.
  NavigatorOptions nav;
  bool keep_nav_options = false;
  double grid_dump_time_s = -1.0;     ///< keep the grid snapshot at this sim time (s); < 0: none
};

struct GoalOutcome {
  Goal goal;
  api::GoalStatus state = api::GoalStatus::kAborted;
  std::string reason;
  double end_time_s = 0.0;  ///< sim time when it finished (s)
};

/// One control tick, for plots and debugging.
struct TickTrace {
  double t_s = 0.0;                 ///< sim time (s)
  double x_m = 0.0, y_m = 0.0, yaw_rad = 0.0;  ///< true pose
  double v_mps = 0.0, omega_radps = 0.0;       ///< the navigator's command
  bool safe = true;                 ///< the local planner found a safe command
  int moving_tracks = 0;            ///< moving obstacles tracked
  double path_offset_m = 0.0;       ///< distance to the path followed (NaN: none)
  double dynamic_clearance_m = 0.0; ///< footprint to the nearest moving obstacle (m)
  double planner_clearance_m = 0.0; ///< the local planner's own clearance estimate (m)
  int obstacle_points = 0;          ///< depth points in the obstacle band in this tick's frames
  bool replanned = false;           ///< the navigator replanned in this tick
  double step_ms = 0.0;             ///< wall time of this tick's step (ms)
  double step_cpu_ms = 0.0;         ///< thread CPU time of this tick's step (ms)
};

struct ClosedLoopResult {
  std::string scenario;
  std::uint64_t seed = 0;
  double start_delay_s = 0.0;
  bool reached = false;             ///< every goal succeeded
  bool collided = false;            ///< the footprint overlapped an obstacle footprint at some check
  double first_collision_s = -1.0;  ///< sim time of the first overlap (s); -1: none
  double min_clearance_m = 0.0;     ///< min distance footprint <-> obstacle footprints (m)
  /// The same for moving obstacles only (m); +inf when the scene has none present.
  double min_dynamic_clearance_m = 0.0;
  double time_s = 0.0;              ///< first goal sent -> last goal finished (s)
  double mean_path_offset_m = 0.0;  ///< mean distance of the true position to the path followed
  double max_path_offset_m = 0.0;
  /// Mean distance of the true position to the first path planned for the current goal (m):
  /// how far avoidance and replanning took the robot from its initial plan.
  double mean_initial_plan_offset_m = 0.0;
  std::vector<GoalOutcome> goals;
  std::vector<double> step_ms;      ///< wall time of each Navigator::step (planning + control)
  std::vector<double> depth_ms;     ///< wall time of each Navigator::update_depth
  std::vector<double> cycle_ms;     ///< per control tick: its depth updates + its step
  /// The same three as CPU time of the calling thread (ms): what the code costs, without the
  /// time the shared machine's other processes took the core away (wall - CPU = waiting).
  std::vector<double> step_cpu_ms, depth_cpu_ms, cycle_cpu_ms;
  int frames = 0;                   ///< depth frames rendered
  std::vector<Eigen::Vector2d> driven;  ///< true xy at each control tick
  std::vector<TickTrace> trace;         ///< every control tick
  GridSnapshot grid_dump;               ///< at options.grid_dump_time_s
  double pose_error_end_m = 0.0;    ///< |estimated - true| position at the end (m)
};

/// The default goal sequence of a scenario (see docs/nav.md). Throws std::invalid_argument for
/// an unknown scenario.
std::vector<Goal> default_goals(const std::string& scenario);

/// Runs one closed-loop episode. Throws std::invalid_argument for an unknown scenario.
ClosedLoopResult run_closed_loop(const ClosedLoopOptions& options);

}  // namespace nav
