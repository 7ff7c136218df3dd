#include "server/daemon/daemon.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <limits>
#include <mutex>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <variant>
#include <vector>

#include "drive/can/socketcan_bus.hpp"
#include "drive/can/udp_tunnel.hpp"
#include "drive/can/virtual_bus.hpp"
#include "api/messages_json.hpp"
#include "drive/sim/cia402_node.hpp"
#include "nav/navigator.hpp"
#include "server/live/allocator.hpp"
#include "server/live/source.hpp"
#include "sim/live_world.hpp"
#include "slam/geometry/stamped_pose.hpp"
#include "slam/io/calibration_file.hpp"
#include "slam/io/dataset.hpp"
#include "slam/io/trajectory.hpp"
#include "slam/odometry/wheel_odometry.hpp"
#include "slam_runner.hpp"

namespace server::daemon {

namespace {

using namespace std::chrono_literals;

using slam::geometry::to_isometry;
constexpr auto to_stamped = slam::geometry::to_stamped_pose;

api::Pose to_api_pose(const api::StampedPose& s) {
  api::Pose p;
  p.x = s.p.x();
  p.y = s.p.y();
  p.z = s.p.z();
  p.qx = s.q_xyzw[0];
  p.qy = s.q_xyzw[1];
  p.qz = s.q_xyzw[2];
  p.qw = s.q_xyzw[3];
  p.yaw = std::atan2(2.0 * (p.qw * p.qz + p.qx * p.qy), 1.0 - 2.0 * (p.qy * p.qy + p.qz * p.qz));
  return p;
}

api::TrajectoryPoint to_point(const api::StampedPose& s) {
  const api::Pose p = to_api_pose(s);
  api::TrajectoryPoint t;
  t.t = s.t;
  t.x = p.x;
  t.y = p.y;
  t.z = p.z;
  t.yaw = p.yaw;
  return t;
}

// RFC 4648 base64 of raw bytes (the map's cells).
std::string base64(const std::uint8_t* data, std::size_t n) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((n + 2) / 3 * 4);
  for (std::size_t i = 0; i < n; i += 3) {
    const std::uint32_t b = (std::uint32_t{data[i]} << 16) | (i + 1 < n ? std::uint32_t{data[i + 1]} << 8 : 0u) |
                            (i + 2 < n ? std::uint32_t{data[i + 2]} : 0u);
    out += k[(b >> 18) & 63];
    out += k[(b >> 12) & 63];
    out += i + 1 < n ? k[(b >> 6) & 63] : '=';
    out += i + 2 < n ? k[b & 63] : '=';
  }
  return out;
}

// The map payload (GET /map, WebSocket "map"; api/openapi.yaml's Map).
std::string map_payload(const nav::GridSnapshot& g, const std::vector<Eigen::Vector2d>& path,
                        const std::vector<nav::TrackedObstacle>& obstacles) {
  std::ostringstream o;
  o.precision(9);
  o << R"({"version":)" << g.version << R"(,"grid":{"resolution_m":)" << g.resolution_m << R"(,"origin_x_m":)"
    << g.origin_x_m << R"(,"origin_y_m":)" << g.origin_y_m << R"(,"width":)" << g.width << R"(,"height":)"
    << g.height << R"(,"encoding":"base64-int8","cells":")"
    << base64(reinterpret_cast<const std::uint8_t*>(g.cells.data()), g.cells.size()) << R"("},"path":[)";
  for (std::size_t i = 0; i < path.size(); ++i) o << (i ? "," : "") << "[" << path[i].x() << "," << path[i].y() << "]";
  o << R"(],"obstacles":[)";
  for (std::size_t i = 0; i < obstacles.size(); ++i) {
    const auto& ob = obstacles[i];
    o << (i ? "," : "") << R"({"x":)" << ob.position_m.x() << R"(,"y":)" << ob.position_m.y() << R"(,"vx":)"
      << ob.velocity_mps.x() << R"(,"vy":)" << ob.velocity_mps.y() << R"(,"radius_m":)" << ob.radius_m
      << R"(,"moving":)" << (ob.moving ? "true" : "false") << "}";
  }
  o << "]}";
  return o.str();
}

double yaw_of(const Eigen::Isometry3d& T) {
  const Eigen::Matrix3d R = T.linear();
  return std::atan2(R(1, 0), R(0, 0));
}

api::LoopEvent::Kind to_api(slam::LoopCorrection::Kind kind) {
  switch (kind) {
    case slam::LoopCorrection::Kind::kLoop: return api::LoopEvent::Kind::kLoop;
    case slam::LoopCorrection::Kind::kRelocalization: return api::LoopEvent::Kind::kRelocalization;
    case slam::LoopCorrection::Kind::kMapLocalized: return api::LoopEvent::Kind::kMapLocalized;
  }
  return api::LoopEvent::Kind::kLoop;
}

api::LoopEvent::Cue to_api(slam::LoopCorrection::Cue cue) {
  switch (cue) {
    case slam::LoopCorrection::Cue::kOrb: return api::LoopEvent::Cue::kOrb;
    case slam::LoopCorrection::Cue::kDepth: return api::LoopEvent::Cue::kDepth;
    case slam::LoopCorrection::Cue::kFloor: return api::LoopEvent::Cue::kFloor;
  }
  return api::LoopEvent::Cue::kOrb;
}

// Sleeps until `deadline` or until `stop` is set (checked every 20 ms at most).
void sleep_until_or_stop(std::chrono::steady_clock::time_point deadline, const std::atomic<bool>& stop) {
  while (!stop.load()) {
    const auto now = std::chrono::steady_clock::now();
    if (now >= deadline) return;
    std::this_thread::sleep_for(std::min<std::chrono::steady_clock::duration>(deadline - now, 20ms));
  }
}

}  // namespace

struct Daemon::Impl {
  Config config;
  Logger log;
  DaemonSeams seams;
  StateBus bus;

  // Source.
  std::unique_ptr<sim::LiveWorld> live;
  std::unique_ptr<slam::io::DatasetPlayer> player;
  std::unique_ptr<live::Source> live_source;  // ros2 / v4l2 (after `slam`: it feeds it)
  api::Calibration calibration;  // after build(), changed only by a live camera's intrinsics, under odo_mutex
  std::vector<live::Stream> stopped_streams;  // the publisher thread's: the last reported set

  // Drive (source sim only).
  std::unique_ptr<drive::VirtualBus> virtual_bus;
  std::unique_ptr<drive::CanBus> node_bus;
  std::unique_ptr<drive::CanBus> master_bus;
  std::unique_ptr<drive::sim::NodeHost> host;
  std::unique_ptr<drive::WheelDriver> driver;
  std::atomic<double> sim_left_radps{0.0}, sim_right_radps{0.0};

  // Estimator: the SLAM thread runs the configured slam::System. Its world frame ("pipeline")
  // is whatever the pipeline chose; T_world_pipeline anchors its first estimate after each
  // (re)start at `anchor` (the true start pose in simulation, the current estimate on a reset).
  // A pipeline with loop closure publishes T_pipeline_body = C * (its own odometry pose), C its
  // drift correction (slam::Estimate::T_world_odom); each change of C comes with a
  // LoopCorrection, which the publisher thread uses to re-express the trajectory already kept.
  mutable std::mutex odo_mutex;
  std::unique_ptr<SlamRunner> slam;
  slam::odometry::WheelOdometryOptions odometry_options;  // effective wheel geometry
  Eigen::Isometry3d T_world_pipeline = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d anchor = Eigen::Isometry3d::Identity();
  bool anchored = false;
  std::optional<api::StampedPose> T_pipeline_body;  // latest, with the loop correction C in it
  std::optional<api::StampedPose> T_odom_body;      // latest, the pipeline's own (C^-1 T_pipeline_body)
  Eigen::Isometry3d C_latest = Eigen::Isometry3d::Identity();  // C of the latest estimate
  std::uint64_t generation = 0;   // pipeline (re)starts: a correction applies to its own run only
  // The SlamRunner epoch of the pipeline this state belongs to: set with every reset of the state
  // (reset_slam, use_intrinsics), under odo_mutex, to what SlamRunner::reset() returned; an
  // estimate of another epoch (an old pipeline still finishing, or its loop thread) is dropped
  // and counted, so it can neither anchor nor move the new run.
  std::uint64_t slam_epoch = 0;
  std::uint64_t stale_estimates = 0;
  std::uint64_t corrections = 0;  // loop corrections received (all runs): their index
  std::uint64_t correction_in_force = 0;  // index of the correction in the latest estimate
  struct PendingLoop {
    std::shared_ptr<const slam::LoopCorrection> correction;
    std::uint64_t index = 0, generation = 0;
    bool anchored = false;  // the run had published poses (there is something to re-express)
    Eigen::Isometry3d T_world_pipeline = Eigen::Isometry3d::Identity();
    double shift_m = 0.0, yaw_change_rad = 0.0;
  };
  std::vector<PendingLoop> pending_loops;  // for the publisher thread
  // The world's re-expression at the robot (new <- old) of each loop correction, for the
  // navigator's grid (nav thread).
  std::vector<Eigen::Isometry3d> pending_grid_corrections;
  std::array<std::uint64_t, 3> loop_counts{};  // by slam::LoopCorrection::Kind
  slam::TrackingState tracking = slam::TrackingState::kNotInitialized;
  bool relocalized_recently = false;
  double slip_factor = 1.0;
  bool slipping = false;
  double yaw_rate_diff_radps = std::numeric_limits<double>::quiet_NaN();
  // The publisher thread's record of each estimated trajectory point (10 Hz): what was shown,
  // and the pipeline's own pose, to re-express it when a loop correction comes. As many as
  // the StateBus keeps, or all of them for output.trajectory_path (read by stop() after the
  // publisher thread is joined).
  struct TrajectoryRecord {
    std::uint64_t seq = 0;         // the StateBus point's
    api::StampedPose shown;        // T_world_body as published (and re-expressed)
    api::StampedPose T_odom_body;  // the pipeline's own pose then
    std::uint64_t generation = 0, correction = 0;
  };
  std::deque<TrajectoryRecord> records;
  const std::size_t record_capacity = StateBusOptions{}.trajectory_capacity;
  // Simulation: sim time -> the daemon's steady clock (the drive's encoder samples are stamped on
  // it, at arrival): the smallest arrival-minus-stamp seen, i.e. the sim-to-steady offset up to
  // the callback's delay, allowed to creep up by 0.1 ms a sample so that a world running behind
  // the wall clock (a loaded machine) stays on the wheels' time base. INT64_MAX: no sample yet.
  std::atomic<std::int64_t> sim_to_steady_ns{INT64_MAX};

  // Arbiter (after the driver: its sink uses it).
  bool estop_applied = false;  // touched by the sink only (serialized by the arbiter)
  // Teleop decision -> driver->command() returned (its RPDOs are on the bus), ns; a ring of the
  // latest kLatencySamples, written by the sink only.
  static constexpr std::size_t kLatencySamples = 4096;
  mutable std::mutex latency_mutex;
  std::vector<std::int64_t> teleop_latency_ns = std::vector<std::int64_t>(kLatencySamples, 0);
  std::uint64_t teleop_latency_count = 0;
  std::string last_release_error;
  std::unique_ptr<CommandArbiter> arbiter;

  // Navigation (sim source): the nav thread feeds the navigator the latest pose and depth frame
  // and hands its suggestion to the arbiter at 10 Hz.
  std::unique_ptr<nav::Navigator> navigator;
  std::mutex depth_mutex;
  std::optional<api::ImageFrame> latest_depth;  // depth only (shared pixels, no copy)
  std::mutex goal_mutex;
  std::uint64_t nav_goal = 0;  // the navigator's id of the goal it pursues
  std::string api_goal;        // ... and the API's
  api::GoalStatus last_goal_state = api::GoalStatus::kAccepted;
  std::string last_goal_reason;
  GoalProgressListener goal_progress;
  std::optional<api::GoalProgress> active_goal;  // for the state (under goal_mutex)
  std::thread nav_thread;

  bool slam_seeded = false;  // use_intrinsics has run once (under odo_mutex)
  // One map save at a time (POST /slam/map/save, the one on stop): they write the same file.
  std::mutex map_save_mutex;
  std::atomic<bool> stop_threads{false};
  std::atomic<bool> running{false};
  bool started = false;
  std::thread tick_thread, publish_thread, replay_thread;

  Impl(Config c, Logger l, DaemonSeams s) : config(std::move(c)), log(std::move(l)), seams(std::move(s)) {}

  void sink(const ArbiterDecision& d) {
    if (!driver) return;  // dataset replay: no wheels; commands refused (the state says so)
    if (d.source == api::CommandSource::kEstop) {
      if (!estop_applied) {
        driver->estop();
        estop_applied = true;
        log.warn("e-stop latched: wheels quick-stopped");
      }
      return;
    }
    if (estop_applied) {
      const std::string why = driver->release();
      if (!why.empty()) {
        if (why != last_release_error) log.warn("e-stop released but the drive stays stopped: " + why);
        last_release_error = why;
        return;
      }
      last_release_error.clear();
      estop_applied = false;
      log.info("e-stop released: drive re-enabled");
    }
    const drive::CommandResult r = driver->command(d.linear_mps, d.angular_radps);
    if (d.source == api::CommandSource::kTeleop) {
      const std::int64_t ns = drive::steady_now().ns() - d.t.ns();
      std::lock_guard<std::mutex> lock(latency_mutex);
      teleop_latency_ns[teleop_latency_count++ % kLatencySamples] = ns;
    }
    if (r == drive::CommandResult::kRefused && (d.linear_mps != 0.0 || d.angular_radps != 0.0))
      log.debug("drive refused a command: " + std::string(drive::to_string(driver->state().stop_reason)));
  }

  void push_wheels(const api::WheelSample& s) { slam->push(s); }
  void push_imu(const api::ImuSample& s) { slam->push(s); }
  void push_frame(const api::ImageFrame& f) {
    if (navigator && !f.depth.empty()) {
      std::lock_guard<std::mutex> lock(depth_mutex);
      latest_depth = api::ImageFrame{f.t, {}, f.depth};
    }
    slam->push(f);
  }

  // Runs on the SLAM thread (or a pipeline's own). A loop correction is only noted here (the
  // re-expression of the trajectory runs on the publisher thread, so the tracker is not held up).
  void on_estimate(const slam::Estimate& e, std::uint64_t epoch) {
    std::lock_guard<std::mutex> lock(odo_mutex);
    if (epoch != slam_epoch) {
      ++stale_estimates;
      return;
    }
    tracking = e.state;
    if (e.relocalized) relocalized_recently = true;
    slip_factor = e.slip_factor;
    slipping = e.slipping;
    yaw_rate_diff_radps = config.pipeline == Pipeline::kIms ? e.yaw_rate_diff_radps
                                                            : std::numeric_limits<double>::quiet_NaN();
    const Eigen::Isometry3d T_odom = e.T_world_odom.inverse() * e.T_world_body;
    if (e.loop) {
      PendingLoop p;
      p.correction = e.loop;
      p.index = ++corrections;
      p.generation = generation;
      p.anchored = anchored;
      p.T_world_pipeline = T_world_pipeline;
      if (anchored) {  // the live pose's jump: with the old correction, then with the new one
        const Eigen::Isometry3d before = T_world_pipeline * C_latest * T_odom;
        const Eigen::Isometry3d after = T_world_pipeline * e.T_world_body;
        p.shift_m = (after.translation() - before.translation()).norm();
        p.yaw_change_rad = std::remainder(yaw_of(after) - yaw_of(before), 2.0 * M_PI);
        if (navigator) pending_grid_corrections.push_back(after * before.inverse());
      }
      correction_in_force = p.index;
      ++loop_counts[static_cast<std::size_t>(e.loop->kind)];
      pending_loops.push_back(std::move(p));
    }
    C_latest = e.T_world_odom;
    if (e.state != slam::TrackingState::kTracking && e.state != slam::TrackingState::kLost) return;
    if (!anchored) {
      T_world_pipeline = anchor * e.T_world_body.inverse();
      anchored = true;
    }
    T_pipeline_body = to_stamped(e.t, e.T_world_body);
    T_odom_body = to_stamped(e.t, T_odom);
  }

  // The latest estimate for the trajectory record (under odo_mutex).
  struct Sample {
    api::StampedPose shown, T_odom_body;
    std::uint64_t generation = 0, correction = 0;
  };
  std::optional<Sample> sample() const {
    std::lock_guard<std::mutex> lock(odo_mutex);
    if (!T_pipeline_body) return std::nullopt;
    return Sample{to_stamped(T_pipeline_body->t, T_world_pipeline * to_isometry(*T_pipeline_body)), *T_odom_body,
                  generation, correction_in_force};
  }

  // Publisher thread: the loop corrections since the last call re-express the trajectory points
  // of their run published under an older correction (StateBus rewrite, seqs kept), then go out
  // as loop events (after the rewrite: a client re-reading on the event gets the new series).
  void apply_loop_corrections() {
    std::vector<PendingLoop> pending;
    {
      std::lock_guard<std::mutex> lock(odo_mutex);
      pending.swap(pending_loops);
    }
    if (pending.empty()) return;
    // Each correction lists every keyframe of its run, so the newest of a run is enough.
    std::vector<api::TrajectoryPoint> rewritten;
    for (std::size_t i = 0; i < pending.size(); ++i) {
      const PendingLoop& p = pending[i];
      const bool newest_of_run = std::none_of(pending.begin() + static_cast<std::ptrdiff_t>(i) + 1, pending.end(),
                                              [&](const PendingLoop& q) { return q.generation == p.generation; });
      if (!p.anchored || !newest_of_run) continue;
      for (TrajectoryRecord& r : records) {
        if (r.generation != p.generation || r.correction >= p.index) continue;
        const Eigen::Isometry3d corrected = slam::apply_loop_correction(
            *p.correction, r.T_odom_body.t, to_isometry(r.T_odom_body), Eigen::Isometry3d::Identity());
        r.shown = to_stamped(r.shown.t, p.T_world_pipeline * corrected);
        r.correction = p.index;
        api::TrajectoryPoint pt = to_point(r.shown);
        pt.seq = r.seq;
        rewritten.push_back(pt);
      }
    }
    const std::uint64_t revision = bus.rewrite_trajectory(TrajectoryKind::kEstimated, rewritten);
    for (const PendingLoop& p : pending) {
      const slam::LoopCorrection& c = *p.correction;
      api::LoopEvent ev;
      ev.kind = to_api(c.kind);
      ev.t = c.t;
      ev.match_t = c.match_t;
      ev.inliers = c.inliers;
      ev.cue = to_api(c.cue);
      ev.shift_m = p.shift_m;
      ev.yaw_change_rad = p.yaw_change_rad;
      ev.trajectory_revision = revision;
      bus.append_loop_event(ev);
      std::ostringstream o;
      o.precision(3);
      o << "slam: " << slam::to_string(c.kind) << " at t " << c.t.seconds() << " s (match t " << c.match_t.seconds()
        << " s, " << c.inliers << " inliers): the pose moved " << p.shift_m << " m, " << p.yaw_change_rad
        << " rad; trajectory re-expressed (" << rewritten.size() << " points, revision " << revision << ")";
      log.info(o.str());
    }
  }

  // Sim time -> steady clock (see sim_to_steady_ns); `arrival` is the steady clock now.
  api::Time sim_to_steady(api::Time t_sim) {
    constexpr std::int64_t kCreepNs = 100'000;
    const std::int64_t offset = drive::steady_now().ns() - t_sim.ns();
    std::int64_t best = sim_to_steady_ns.load();
    std::int64_t next = 0;
    do {
      next = best == INT64_MAX ? offset : std::min(offset, best + kCreepNs);
    } while (!sim_to_steady_ns.compare_exchange_weak(best, next));
    return api::Time::from_ns(t_sim.ns() + next);
  }

  std::optional<api::StampedPose> estimate() const {
    std::lock_guard<std::mutex> lock(odo_mutex);
    if (!T_pipeline_body) return std::nullopt;
    return to_stamped(T_pipeline_body->t, T_world_pipeline * to_isometry(*T_pipeline_body));
  }

  void build() {
    const Config& c = config;
    if (c.source.kind == SourceKind::kSim) {
      sim::LiveWorldOptions wo;
      wo.scenario = c.source.scenario;
      wo.seed = c.source.seed;
      wo.speed_factor = c.source.speed_factor;
      wo.render = c.source.render;
      sim::LiveCallbacks cb;
      // The sim's IMU and camera are stamped in sim time, the drive's encoder samples on the
      // daemon's clock (steady_now); map sim time onto it so the engine sees one time base (the
      // sim runs in real time, speed_factor 1, when it drives through the CAN chain).
      cb.on_imu = [this](const api::ImuSample& s) {
        api::ImuSample r = s;
        r.t = sim_to_steady(s.t);
        push_imu(r);
      };
      if (c.source.render) {
        cb.on_frame = [this](const api::ImageFrame& f) {
          api::ImageFrame r = f;
          r.t = sim_to_steady(f.t);
          push_frame(r);
        };
      }
      try {
        live = std::make_unique<sim::LiveWorld>(wo, std::move(cb));
      } catch (const std::invalid_argument& e) {
        throw ConfigError(std::string("source.scenario: ") + e.what());
      }
      calibration = live->calibration();
      if (c.source.speed_factor != 1.0)
        log.warn("source.speed_factor != 1: the drive chain runs in wall time, the odometry will be off");
    } else if (c.source.kind == SourceKind::kDataset) {
      slam::io::PlayerOptions po;
      po.decode_images = c.pipeline != Pipeline::kOdometry;  // the odometry does not look at frames
      player = std::make_unique<slam::io::DatasetPlayer>(c.source.dataset_path, po);
      if (player->has_calibration()) calibration = player->calibration();
      for (const auto& w : player->report().warnings) log.warn("dataset: " + w);
    } else if (c.source.kind == SourceKind::kRos2 || c.source.kind == SourceKind::kV4l2) {
      if (!c.source.calibration_path.empty()) {
        try {
          calibration = slam::io::read_calibration_json(c.source.calibration_path);
        } catch (const std::exception& e) {
          throw ConfigError(std::string("source.calibration_path: ") + e.what());
        }
      } else {
        log.warn("source.calibration_path is empty: built-in extrinsics and wheel geometry (T_body_camera identity); "
                 "intrinsics wait for CameraInfo");
      }
    } else {
      throw ConfigError("source.kind \"camera\": use \"ros2\" or \"v4l2\"");
    }

    odometry_options = slam::odometry::WheelOdometryOptions::from_calibration(calibration);
    if (c.drive.wheel_radius_m) odometry_options.wheel_radius_m = *c.drive.wheel_radius_m;
    if (c.drive.track_width_m) odometry_options.track_width_m = *c.drive.track_width_m;
    calibration.wheel_radius_m = odometry_options.wheel_radius_m;
    calibration.track_width_m = odometry_options.track_width_m;
    SlamRunnerOptions so;
    so.system.pipeline = to_string(c.pipeline);
    so.system.keep_trajectory = false;  // the daemon keeps its own 10 Hz series
    so.system.loop = c.slam.loop;
    so.system.load_map = c.slam.load_map;
    so.factory = seams.make_system;
    if (!c.slam.save_map.empty()) {  // found out now, not when the map is to be written
      const std::filesystem::path folder = std::filesystem::absolute(c.slam.save_map).parent_path();
      std::error_code ec;
      if (!std::filesystem::is_directory(folder, ec))
        throw ConfigError("slam.save_map: the folder " + folder.string() + " does not exist");
    }
    try {
      slam = std::make_unique<SlamRunner>(
          so, calibration, [this](const slam::Estimate& e, std::uint64_t epoch) { on_estimate(e, epoch); });
    } catch (const std::invalid_argument& e) {
      throw ConfigError(std::string("pipeline: ") + e.what());
    } catch (const std::runtime_error& e) {  // the map file or the vocabulary
      throw ConfigError(std::string(c.slam.load_map.empty() ? "slam: " : "slam.load_map: ") + e.what());
    }

    // A live source drives real wheels over CAN (socketcan / udp); with transport "sim" there is
    // nothing to simulate, so no drive (as for a dataset).
    const bool live_input = c.source.kind == SourceKind::kRos2 || c.source.kind == SourceKind::kV4l2;
    if (c.source.kind == SourceKind::kSim || (live_input && c.drive.transport != Transport::kSim)) build_drive();
    if (live_input) build_live_source();
    if ((c.source.kind == SourceKind::kSim || (live_input && driver)) && c.nav_enabled) {
      nav::NavigatorOptions no;
      no.local.max_speed_mps = std::min(no.local.max_speed_mps, c.drive.max_linear_mps);
      no.local.max_yaw_rate_radps = std::min(no.local.max_yaw_rate_radps, c.drive.max_angular_radps);
      navigator = nav::create_navigator(no);
    }

    ArbiterOptions ao;
    ao.max_linear_mps = c.drive.max_linear_mps;
    ao.max_angular_radps = c.drive.max_angular_radps;
    arbiter = std::make_unique<CommandArbiter>(
        ao, [this](const ArbiterDecision& d) { sink(d); }, [] { return drive::steady_now(); });
  }

  void build_live_source() {
    const SourceConfig& s = config.source;
    live::SampleSink sink;
    sink.frame = [this](const api::ImageFrame& f) { push_frame(f); };
    sink.imu = [this](const api::ImuSample& x) { push_imu(x); };
    sink.wheels = [this](const api::WheelSample& w) { push_wheels(w); };
    sink.intrinsics = [this](const api::CameraIntrinsics& k) { use_intrinsics(k); };
    const live::Clock clock = [] { return drive::steady_now(); };
    try {
      if (s.kind == SourceKind::kRos2) {
        live::Ros2SourceOptions o;
        o.domain_id = static_cast<std::uint32_t>(config.dds.domain_id);
        o.cyclone_config = config.dds.config;
        o.ros_namespace = config.dds.robot_name;
        o.color_topic = s.color_topic;
        o.depth_topic = s.depth_topic;
        o.camera_info_topic = s.camera_info_topic;
        o.imu_topic = s.imu_topic;
        o.wheels_topic = driver ? "" : s.wheels_topic;  // the CAN drive's encoders feed the engine
        o.left_wheel_joint = s.left_wheel_joint;
        o.right_wheel_joint = s.right_wheel_joint;
        o.reliable = s.reliable;
        o.pair_tolerance_s = s.pair_tolerance_s;
        o.max_stamp_age_s = s.max_stamp_age_s;
        o.max_stamp_lead_s = s.max_stamp_lead_s;
        o.stream_timeout_s = s.stream_timeout_s;
        o.intrinsics = calibration.camera;
        live_source = live::create_ros2_source(std::move(o), std::move(sink), clock);
      } else {
        live::V4l2SourceOptions o;
        o.color_device = s.color_device;
        o.depth_device = s.depth_device;
        o.depth_registered = s.depth_registered;
        o.width = s.width;
        o.height = s.height;
        o.fps = s.fps;
        o.depth_scale = s.depth_scale;
        o.pair_tolerance_s = s.pair_tolerance_s;
        o.stream_timeout_s = s.stream_timeout_s;
        o.intrinsics = calibration.camera;
        live_source = live::create_v4l2_source(std::move(o), std::move(sink), clock);
      }
    } catch (const std::invalid_argument& e) {
      throw ConfigError(std::string("source: ") + e.what());
    }
  }

  // A live camera's intrinsics (CameraInfo; the calibration file's for v4l2), before the first
  // frame that uses them: the pipeline restarts with them when they differ from its own.
  void use_intrinsics(const api::CameraIntrinsics& k) {
    {
      std::lock_guard<std::mutex> lock(odo_mutex);
      const api::CameraIntrinsics& c = calibration.camera;
      if (c.width == k.width && c.height == k.height && c.fx == k.fx && c.fy == k.fy && c.cx == k.cx &&
          c.cy == k.cy && c.distortion == k.distortion && slam_seeded)
        return;
      calibration.camera = k;
      slam_seeded = true;
      reset_run_state();  // a new pipeline: anchored again at its first estimate
      slam_epoch = slam->reset(calibration);  // under odo_mutex: the old pipeline's estimates are stale from here
    }
    std::ostringstream o;
    o << "camera intrinsics " << k.width << "x" << k.height << " fx " << k.fx << " fy " << k.fy << " cx " << k.cx
      << " cy " << k.cy << " (" << k.distortion.size() << " distortion coefficients): pipeline (re)started with them";
    log.info(o.str());
  }

  // A new run's state, before the pipeline restarts (under odo_mutex): unanchored, no pose.
  void reset_run_state() {
    anchored = false;
    ++generation;
    T_pipeline_body.reset();
    T_odom_body.reset();
    C_latest = Eigen::Isometry3d::Identity();
    tracking = slam::TrackingState::kNotInitialized;
  }

  void build_drive() {
    const Config& c = config;
    drive::DriverConfig dc;
    dc.left_node = static_cast<std::uint8_t>(c.drive.left_node_id);
    dc.right_node = static_cast<std::uint8_t>(c.drive.right_node_id);
    dc.kinematics.wheel_radius_m = odometry_options.wheel_radius_m;
    dc.kinematics.track_width_m = odometry_options.track_width_m;
    dc.command_timeout = std::chrono::milliseconds(static_cast<std::int64_t>(std::lround(c.drive.watchdog_s * 1000.0)));
    dc.log = [this](const std::string& line) { log.info("drive: " + line); };

    switch (c.drive.transport) {
      case Transport::kSim: {
        virtual_bus = std::make_unique<drive::VirtualBus>();
        node_bus = virtual_bus->open("drives");
        master_bus = virtual_bus->open("master");
        host = std::make_unique<drive::sim::NodeHost>(*node_bus);
        // Coupled to the LiveWorld's wheels as in tests/integration/sim_drive_test.cpp.
        drive::sim::Cia402NodeOptions left;
        left.node_id = dc.left_node;
        left.on_velocity = [this, g = left.gear_ratio](double motor_radps) {
          sim_left_radps.store(motor_radps / g);
          live->set_left_wheel_speed(motor_radps / g);
        };
        left.external_position_rad = [this, g = left.gear_ratio] { return live->wheel_angles_rad().first * g; };
        drive::sim::Cia402NodeOptions right = left;
        right.node_id = dc.right_node;
        right.on_velocity = [this, g = right.gear_ratio](double motor_radps) {
          sim_right_radps.store(motor_radps / g);
          live->set_right_wheel_speed(motor_radps / g);
        };
        right.external_position_rad = [this, g = right.gear_ratio] { return live->wheel_angles_rad().second * g; };
        host->add(left);
        host->add(right);
        break;
      }
      case Transport::kSocketCan: {
        drive::SocketCanOptions so;
        so.interface = c.drive.interface;
        master_bus = std::make_unique<drive::SocketCanBus>(so);
        break;
      }
      case Transport::kUdp: {
        drive::UdpTunnelOptions uo;
        try {
          uo.bind = drive::UdpEndpoint::parse(c.drive.udp_bind);
          uo.peer = drive::UdpEndpoint::parse(c.drive.udp_peer);
        } catch (const std::invalid_argument& e) {
          throw ConfigError(std::string("drive.udp_bind/udp_peer: ") + e.what());
        }
        master_bus = std::make_unique<drive::UdpTunnelBus>(uo);
        break;
      }
    }
    driver = drive::make_canopen_driver(*master_bus, dc);
    driver->set_encoder_callback([this](const api::WheelSample& s) { push_wheels(s); });
  }

  api::RobotState make_state(const std::optional<api::StampedPose>& est,
                             const std::optional<api::StampedPose>& truth) const {
    api::RobotState st;
    st.stamp = est ? est->t : drive::steady_now();
    if (est) st.pose = to_api_pose(*est);
    {
      std::lock_guard<std::mutex> lock(odo_mutex);
      switch (tracking) {
        case slam::TrackingState::kNotInitialized:
        case slam::TrackingState::kInitializing: st.tracking = api::TrackingState::kInitializing; break;
        case slam::TrackingState::kTracking:
          st.tracking = relocalized_recently ? api::TrackingState::kRelocalized : api::TrackingState::kTracking;
          break;
        case slam::TrackingState::kLost: st.tracking = api::TrackingState::kLost; break;
      }
      st.slip.factor = slip_factor;
      st.slip.slipping = slipping;
    }
    if (live_source && !live_source->health().stopped().empty()) st.tracking = api::TrackingState::kLost;
    st.estop = arbiter->estopped();
    st.command_source = arbiter->last().source;
    if (driver) {
      const drive::DriverState ds = driver->state();
      st.velocity.linear_mps = ds.actual.v_mps;
      st.velocity.angular_radps = ds.actual.omega_radps;
      const bool stopped_by_fault = ds.stop_reason != drive::StopReason::kNone &&
                                    ds.stop_reason != drive::StopReason::kEstop &&
                                    ds.stop_reason != drive::StopReason::kStopped;
      static const char* names[2] = {"left", "right"};
      for (int i = 0; i < 2; ++i) {
        api::DriveState d;
        d.name = names[i];
        d.state = drive::to_string(ds.wheels[static_cast<std::size_t>(i)].axis.state);
        if (stopped_by_fault)
          d.fault = std::string(drive::to_string(ds.stop_reason)) +
                    (ds.stop_detail.empty() ? "" : ": " + ds.stop_detail);
        st.drives.push_back(std::move(d));
      }
    } else {
      st.drives.push_back({"drive", "none",
                           player ? "no drive: dataset replay, commands are refused"
                                  : "no drive: a live source with drive.transport \"sim\", commands are refused"});
    }
    if (st.estop) st.mode = api::RobotMode::kEmergency;
    else if (std::abs(st.velocity.linear_mps) > 0.01 || std::abs(st.velocity.angular_radps) > 0.01)
      st.mode = api::RobotMode::kMoving;
    else st.mode = api::RobotMode::kIdle;
    st.map_name = config.source.kind == SourceKind::kSim       ? config.source.scenario
                  : config.source.kind == SourceKind::kDataset ? config.source.dataset_path
                                                               : std::string(to_string(config.source.kind));
    if (truth) st.ground_truth = to_api_pose(*truth);
    {
      std::lock_guard<std::mutex> lock(const_cast<std::mutex&>(goal_mutex));
      st.goal = active_goal;
    }
    return st;
  }

  void publish_loop() {
    constexpr auto period = std::chrono::nanoseconds(1'000'000'000 / 30);
    auto next = std::chrono::steady_clock::now();
    for (std::uint64_t k = 0; !stop_threads.load(); ++k) {
      if (live_source && k % 3 == 0) report_streams();
      apply_loop_corrections();
      const auto est = estimate();
      std::optional<api::StampedPose> truth;
      if (live) truth = live->ground_truth();
      bus.publish_state(make_state(est, truth));
      if (k % 3 == 0) {  // 10 Hz
        {
          api::SlipPoint sp;
          {
            std::lock_guard<std::mutex> lock(odo_mutex);
            sp.factor = slip_factor;
            sp.slipping = slipping;
            sp.yaw_rate_diff_radps = yaw_rate_diff_radps;
            relocalized_recently = false;  // "relocalized" shows for one 10 Hz period at least
          }
          sp.t = est ? est->t : drive::steady_now();
          bus.append_slip(sp);
        }
        if (const auto s = sample()) {
          const std::uint64_t seq = bus.append_trajectory(TrajectoryKind::kEstimated, to_point(s->shown));
          records.push_back({seq, s->shown, s->T_odom_body, s->generation, s->correction});
          // All of them are kept when they are to be written, else as many as the bus keeps.
          if (!config.trajectory_path && records.size() > record_capacity) records.pop_front();
        }
        if (truth) {
          api::TrajectoryPoint p = to_point(*truth);
          p.t = est ? est->t : drive::steady_now();  // one time base with the estimate
          bus.append_trajectory(TrajectoryKind::kGroundTruth, p);
        }
      }
      next += period;
      sleep_until_or_stop(next, stop_threads);
    }
  }

  // Logs a live stream that stops or comes back (the state says "lost" meanwhile).
  void report_streams() {
    const live::HealthSnapshot h = live_source->health();
    const std::vector<live::Stream> now = h.stopped();
    for (live::Stream s : now)
      if (std::find(stopped_streams.begin(), stopped_streams.end(), s) == stopped_streams.end())
        log.warn(std::string("source: stream ") + live::to_string(s) + " stopped (nothing for source.stream_timeout_s): " +
                 "tracking reported lost, navigation stops");
    for (live::Stream s : stopped_streams)
      if (std::find(now.begin(), now.end(), s) == now.end())
        log.info(std::string("source: stream ") + live::to_string(s) + " is back");
    stopped_streams = now;
  }

  // "" when the navigator takes the goal, else why not.
  std::string start_goal(const api::Goal& g) {
    if (!navigator) return "no navigator runs (" + std::string(player ? "dataset replay has no wheels" : "nav.enabled is false") + ")";
    const nav::SetGoalResult r = navigator->set_goal({g.x, g.y, g.yaw});
    if (!r.accepted) return r.reason;
    std::lock_guard<std::mutex> lock(goal_mutex);
    nav_goal = r.goal_id;
    api_goal = g.id;
    last_goal_state = api::GoalStatus::kAccepted;
    last_goal_reason.clear();
    active_goal = api::GoalProgress{g.id, api::GoalStatus::kAccepted};
    return "";
  }

  void cancel_goal(const std::string& id) {
    if (!navigator) return;
    {
      std::lock_guard<std::mutex> lock(goal_mutex);
      if (id != api_goal) return;
    }
    navigator->cancel("canceled by client");
  }

  void nav_loop() {
    constexpr auto period = 100ms;  // 10 Hz
    auto next = std::chrono::steady_clock::now();
    api::Time depth_used;
    bool suggesting = false;
    std::uint64_t published_grid = 0;
    auto last_map = std::chrono::steady_clock::now() - 10s;
    while (!stop_threads.load()) {
      const api::Time now = drive::steady_now();
      const auto est = estimate();
      bool tracking_ok = false;
      api::Calibration cal;
      std::vector<Eigen::Isometry3d> corrections;
      {
        std::lock_guard<std::mutex> lock(odo_mutex);
        tracking_ok = tracking == slam::TrackingState::kTracking;
        cal = calibration;
        corrections.swap(pending_grid_corrections);  // taken after est: est's own are among them
      }
      // A loop moved the world: the grid moves with it before the corrected pose maps into it.
      for (const Eigen::Isometry3d& T_new_old : corrections) navigator->apply_correction(T_new_old);
      // A live stream that stopped counts as lost tracking: the navigator stops the robot.
      if (tracking_ok && live_source && !live_source->health().stopped().empty()) tracking_ok = false;
      if (est) navigator->update_pose(est->t, to_isometry(*est), tracking_ok);
      std::optional<api::ImageFrame> depth;
      {
        std::lock_guard<std::mutex> lock(depth_mutex);
        if (latest_depth && latest_depth->t > depth_used) depth = latest_depth;
      }
      if (depth && est && tracking_ok) {
        depth_used = depth->t;
        navigator->update_depth(depth->t, depth->depth, cal.camera, to_isometry(*est) * cal.T_body_camera);
      }
      // E-stop ends the goal: nothing resumes by itself on release.
      if (arbiter->estopped() && !navigator->status().finished() && navigator->status().goal_id != 0)
        navigator->cancel("e-stop");
      const nav::StepResult r = navigator->step(now);
      if (r.drive) {
        arbiter->suggest_goal(r.v_mps, r.omega_radps);
        suggesting = true;
      } else if (suggesting) {
        arbiter->clear_goal();
        suggesting = false;
      }
      report_goal(r.status);
      const auto wall = std::chrono::steady_clock::now();
      if (wall - last_map >= 1s) {
        nav::GridSnapshot g = navigator->grid_snapshot();
        if (g.version != published_grid && g.width > 0) {
          published_grid = g.version;
          bus.publish_map(std::make_shared<const std::string>(
              map_payload(g, navigator->planned_path(), navigator->tracked_obstacles())));
        }
        last_map = wall;
      }
      next += period;
      sleep_until_or_stop(next, stop_threads);
    }
    arbiter->clear_goal();
  }

  void report_goal(const nav::GoalStatus& s) {
    std::string id;
    bool changed = false;
    {
      std::lock_guard<std::mutex> lock(goal_mutex);
      if (s.goal_id == 0 || s.goal_id != nav_goal || api_goal.empty()) return;
      id = api_goal;
      changed = s.state != last_goal_state || s.reason != last_goal_reason;
      last_goal_state = s.state;
      last_goal_reason = s.reason;
      if (s.finished()) {
        active_goal.reset();
        api_goal.clear();
      } else {
        active_goal = api::GoalProgress{id, s.state, s.distance_remaining_m, s.eta_s};
      }
    }
    if (s.finished() && changed) log.info("goal " + id + ": " + std::string(api::to_string(s.state)) + (s.reason.empty() ? "" : ": " + s.reason));
    if (goal_progress) goal_progress(id, s.state, s.reason, s.distance_remaining_m, s.eta_s);
  }

  void tick_loop() {
    constexpr auto period = 20ms;  // 50 Hz
    auto next = std::chrono::steady_clock::now();
    while (!stop_threads.load()) {
      arbiter->tick();
      next += period;
      sleep_until_or_stop(next, stop_threads);
    }
  }

  void replay_loop() {
    const double rate = config.source.replay_rate;
    const auto wall0 = std::chrono::steady_clock::now();
    std::optional<api::Time> t0;
    std::size_t samples = 0;
    try {
      while (!stop_threads.load()) {
        auto s = player->next();
        if (!s) {
          log.info("dataset replay finished after " + std::to_string(samples) + " samples");
          return;
        }
        const api::Time t = slam::io::sample_time(*s);
        if (!t0) t0 = t;
        const double dt_s = api::seconds_between(t, *t0) / rate;
        sleep_until_or_stop(wall0 + std::chrono::nanoseconds(static_cast<std::int64_t>(dt_s * 1e9)), stop_threads);
        if (const auto* imu = std::get_if<api::ImuSample>(&*s)) push_imu(*imu);
        else if (const auto* w = std::get_if<api::WheelSample>(&*s)) push_wheels(*w);
        else if (const auto* f = std::get_if<api::ImageFrame>(&*s)) push_frame(*f);  // empty images for odometry
        ++samples;
      }
    } catch (const std::exception& e) {
      log.error(std::string("dataset replay stopped: ") + e.what());
    }
  }
};

Daemon::Daemon(Config config, Logger logger, DaemonSeams seams)
    : impl_(std::make_unique<Impl>(std::move(config), std::move(logger), std::move(seams))) {
  impl_->build();
}

Daemon::~Daemon() { stop(); }

std::string Daemon::start() {
  Impl& m = *impl_;
  if (m.started) return "";
  m.started = true;
  for (const auto& line : describe(m.config)) m.log.info("config: " + line);
  m.log.info("config: wheel_radius_m (effective) = " + std::to_string(m.odometry_options.wheel_radius_m) + " m");
  m.log.info("config: track_width_m (effective) = " + std::to_string(m.odometry_options.track_width_m) + " m");
  if (m.host) {
    if (const std::error_code ec = m.host->start()) {
      m.running = true;
      stop();
      return "simulated drives: " + ec.message();
    }
  }
  if (m.live) {
    std::lock_guard<std::mutex> lock(m.odo_mutex);
    m.anchor = to_isometry(m.live->ground_truth());
  }
  m.slam->start();
  if (m.live) m.live->start();
  if (m.live_source) {
    // Camera images at 30 Hz: keep freed image buffers in the process (server/live/allocator.hpp;
    // without it the best-effort path lost 7-10 ms a frame to page faults, bench/RESULTS.md).
    m.log.info(live::keep_image_memory().describe());
    const std::string why = m.live_source->start();
    if (!why.empty()) {
      m.running = true;
      stop();
      return why;
    }
  }
  if (m.driver) {
    const std::string why = m.driver->start();
    if (!why.empty()) {
      m.running = true;
      stop();
      return "drive: " + why;
    }
  }
  m.stop_threads = false;
  m.running = true;
  m.tick_thread = std::thread([&m] { m.tick_loop(); });
  m.publish_thread = std::thread([&m] { m.publish_loop(); });
  if (m.player) m.replay_thread = std::thread([&m] { m.replay_loop(); });
  if (m.navigator) m.nav_thread = std::thread([&m] { m.nav_loop(); });
  m.log.info(std::string("started: source ") + to_string(m.config.source.kind) +
             (m.driver ? std::string(", drive over ") + to_string(m.config.drive.transport) : ", no drive"));
  return "";
}

void Daemon::stop() {
  Impl& m = *impl_;
  if (!m.running.exchange(false)) return;
  // 1. Wheels to zero: the arbiter latches (its sink quick-stops the drive), then wait for the
  //    wheels to stand (bounded) and stop the driver.
  if (m.arbiter) m.arbiter->estop();
  if (m.driver) {
    const auto end = std::chrono::steady_clock::now() + 1500ms;
    while (std::chrono::steady_clock::now() < end) {
      const drive::DriverState ds = m.driver->state();
      if (!ds.started || (std::abs(ds.wheels[0].actual_radps) < 0.02 && std::abs(ds.wheels[1].actual_radps) < 0.02))
        break;
      std::this_thread::sleep_for(10ms);
    }
    m.driver->stop();
  }
  // 2. Threads.
  m.stop_threads = true;
  for (std::thread* t : {&m.nav_thread, &m.tick_thread, &m.publish_thread, &m.replay_thread})
    if (t->joinable()) t->join();
  if (m.host) m.host->stop();
  if (m.live) {
    m.live->set_wheel_speeds(0.0, 0.0);  // the plant, in case a node stopped mid-ramp
    m.live->stop();
  }
  if (m.live_source) m.live_source->stop();  // no sink callback after this
  m.slam->stop();
  m.bus.close();
  // 3. Outputs.
  if (!m.config.slam.save_map.empty()) {
    try {
      std::lock_guard<std::mutex> lock(m.map_save_mutex);  // after a save still under way
      const auto counters = m.slam->pipeline_counters();
      const auto keyframes = counters.find("loop_map_keyframes");
      if (keyframes != counters.end() && keyframes->second < 2.0) {
        // An empty map, or one of the start keyframe alone (a robot that never moved), would
        // replace what a POST /slam/map/save (or an earlier run) wrote there.
        m.log.warn("slam.save_map: not written on stop: the pipeline has " +
                   std::to_string(static_cast<int>(keyframes->second)) + " keyframe(s), no map worth keeping (" +
                   m.config.slam.save_map + " keeps what it had)");
      } else {
        m.slam->save_map(m.config.slam.save_map);
        m.log.info("slam: map written to " + m.config.slam.save_map);
      }
    } catch (const std::exception& e) {
      m.log.error(std::string("slam.save_map: cannot write the map: ") + e.what());
    }
  }
  if (m.config.trajectory_path) {
    std::vector<api::StampedPose> poses;
    poses.reserve(m.records.size());
    for (const auto& r : m.records) poses.push_back(r.shown);  // the publisher thread is joined
    if (poses.empty()) {
      m.log.warn("no estimated pose to write to " + *m.config.trajectory_path);
    } else {
      try {
        slam::io::write_tum_trajectory(*m.config.trajectory_path, poses);
        m.log.info("trajectory (" + std::to_string(poses.size()) + " poses, TUM) written to " +
                   *m.config.trajectory_path);
      } catch (const std::exception& e) {
        m.log.error(std::string("cannot write the trajectory: ") + e.what());
      }
    }
  }
  m.log.info("stopped");
}

bool Daemon::running() const { return impl_->running.load(); }
StateBus& Daemon::state_bus() { return impl_->bus; }
CommandArbiter& Daemon::arbiter() { return *impl_->arbiter; }
const Config& Daemon::config() const { return impl_->config; }

void Daemon::reset_slam() {
  Impl& m = *impl_;
  {
    // One critical section with the estimates (on_estimate): the anchor is the latest estimate,
    // and from the state reset on only the new pipeline's epoch counts (lock order: odo_mutex,
    // then the runner's; the runner calls on_estimate under neither of its locks).
    std::lock_guard<std::mutex> lock(m.odo_mutex);
    if (m.T_pipeline_body) m.anchor = m.T_world_pipeline * to_isometry(*m.T_pipeline_body);
    m.reset_run_state();
    m.slam_epoch = m.slam->reset();
  }
  m.log.info("estimator reset (anchored at the current estimated pose)");
}

std::variant<api::MapSaved, api::ApiError> Daemon::save_map() {
  Impl& m = *impl_;
  const Config& c = m.config;
  const auto refuse = [](std::string why) { return api::ApiError{api::ErrorCode::kConflict, std::move(why)}; };
  if (c.pipeline == Pipeline::kOdometry)
    return refuse("loop closure is off (pipeline \"odometry\"): there is no map to save");
  if (!c.slam.loop) return refuse("loop closure is off (slam.loop false): there is no map to save");
  if (c.slam.save_map.empty())
    return refuse("no slam.save_map path is configured: the map is written there and nowhere else");
  std::lock_guard<std::mutex> lock(m.map_save_mutex);
  if (!m.running.load()) return refuse("robotd is not running");
  const auto count = [&](const char* name) -> std::optional<double> {
    const auto counters = m.slam->pipeline_counters();
    const auto it = counters.find(name);
    if (it == counters.end()) return std::nullopt;
    return it->second;
  };
  const std::optional<double> keyframes = count("loop_map_keyframes");
  if (!keyframes) return refuse("the " + m.slam->pipeline() + " pipeline keeps no loop-closure map");
  if (*keyframes < 1.0)
    return refuse("the pipeline has no keyframes yet (it makes them once it tracks): nothing to save");
  const auto t0 = std::chrono::steady_clock::now();
  try {
    m.slam->save_map(c.slam.save_map);
  } catch (const std::exception& e) {
    m.log.error(std::string("slam.save_map: cannot write the map: ") + e.what());
    return api::ApiError{api::ErrorCode::kInternal, std::string("cannot write the map: ") + e.what()};
  }
  api::MapSaved out;
  out.milliseconds = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  out.path = c.slam.save_map;
  out.keyframes = static_cast<std::uint64_t>(count("map_saved_keyframes").value_or(*keyframes));
  std::error_code ec;
  out.bytes = std::filesystem::file_size(c.slam.save_map, ec);  // ours: saves are serialized
  if (ec) out.bytes = 0;
  std::ostringstream o;
  o.precision(4);
  o << "slam: map saved while running to " << out.path << " (" << out.keyframes << " keyframes, " << out.bytes
    << " bytes, " << out.milliseconds << " ms)";
  m.log.info(o.str());
  return out;
}

std::string Daemon::start_goal(const api::Goal& goal) { return impl_->start_goal(goal); }
void Daemon::cancel_goal(const std::string& goal_id) { impl_->cancel_goal(goal_id); }
void Daemon::set_goal_progress_listener(GoalProgressListener listener) { impl_->goal_progress = std::move(listener); }

std::optional<api::StampedPose> Daemon::ground_truth() const {
  if (!impl_->live) return std::nullopt;
  return impl_->live->ground_truth();
}

std::optional<drive::DriverState> Daemon::drive_state() const {
  if (!impl_->driver) return std::nullopt;
  return impl_->driver->state();
}

std::array<double, 2> Daemon::sim_wheel_speeds_radps() const {
  return {impl_->sim_left_radps.load(), impl_->sim_right_radps.load()};
}

std::string Daemon::metrics_text() const {
  const Impl& m = *impl_;
  std::vector<std::int64_t> samples;
  std::uint64_t count = 0;
  {
    std::lock_guard<std::mutex> lock(m.latency_mutex);
    count = m.teleop_latency_count;
    const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(count, Impl::kLatencySamples));
    samples.assign(m.teleop_latency_ns.begin(), m.teleop_latency_ns.begin() + static_cast<std::ptrdiff_t>(n));
  }
  std::sort(samples.begin(), samples.end());
  const auto quantile = [&](double q) -> double {
    if (samples.empty()) return 0.0;
    const auto rank = static_cast<std::size_t>(std::ceil(q * static_cast<double>(samples.size())));
    return static_cast<double>(samples[std::clamp<std::size_t>(rank, 1, samples.size()) - 1]) * 1e-9;
  };
  std::ostringstream o;
  o << "# HELP robotd_teleop_to_wheel_command_seconds Teleop decision to the drive's wheel command "
       "frames written (latest 4096 commands).\n"
       "# TYPE robotd_teleop_to_wheel_command_seconds summary\n";
  for (const double q : {0.5, 0.99, 1.0})
    o << "robotd_teleop_to_wheel_command_seconds{quantile=\"" << q << "\"} " << quantile(q) << "\n";
  o << "robotd_teleop_to_wheel_command_seconds_count " << count << "\n";
  const SlamRunnerCounters sc = m.slam->counters();
  const auto counter = [&o](const char* name, const char* help, std::uint64_t v) {
    o << "# HELP robotd_slam_" << name << "_total " << help << "\n# TYPE robotd_slam_" << name
      << "_total counter\nrobotd_slam_" << name << "_total " << v << "\n";
  };
  counter("samples_in", "Sensor samples handed to the SLAM thread.", sc.samples_in);
  counter("frames_dropped", "Camera frames dropped because the tracker was behind.", sc.frames_dropped);
  counter("samples_dropped", "IMU/wheel samples dropped on a full queue.", sc.samples_dropped);
  counter("late_samples", "Samples older than one already processed, dropped.", sc.late_samples);
  counter("estimates", "Estimates out of the pipeline.", sc.estimates);
  counter("resets", "Pipeline resets (POST /slam/reset, new camera intrinsics).", sc.resets);
  counter("map_load_failures", "Pipeline restarts that could not load slam.load_map (they ran without it).",
          sc.map_load_failures);
  std::array<std::uint64_t, 3> loops{};
  std::uint64_t stale = 0;
  {
    std::lock_guard<std::mutex> lock(m.odo_mutex);
    loops = m.loop_counts;
    stale = m.stale_estimates;
  }
  counter("stale_estimates",
          "Estimates of a pipeline already reset (POST /slam/reset, new intrinsics) that came after the reset: dropped.",
          stale);
  o << "# HELP robotd_slam_loop_corrections_total Loop-closure corrections of the estimate, by kind.\n"
       "# TYPE robotd_slam_loop_corrections_total counter\n";
  for (const auto kind : {slam::LoopCorrection::Kind::kLoop, slam::LoopCorrection::Kind::kRelocalization,
                          slam::LoopCorrection::Kind::kMapLocalized})
    o << "robotd_slam_loop_corrections_total{kind=\"" << slam::to_string(kind) << "\"} "
      << loops[static_cast<std::size_t>(kind)] << "\n";
  if (m.live_source) {
    // The frames the SLAM thread dropped because the tracker was behind (every frame of a live
    // source goes there) are counted on the source's image streams too.
    live::HealthSnapshot h = m.live_source->health();
    for (live::Stream s : {live::Stream::kColor, live::Stream::kDepth}) {
      live::StreamSnapshot& x = h.streams[static_cast<std::size_t>(s)];
      if (x.expected) x.by_reason[static_cast<std::size_t>(live::Reason::kEngineBehind)] += sc.frames_dropped;
    }
    o << live::metrics_text(h, m.live_source->type());
  }
  return o.str();
}

}  // namespace server::daemon
