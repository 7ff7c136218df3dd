#include "slam/rgbd/omff_system.hpp"

#include <Eigen/Eigenvalues>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <unordered_map>
#include <unordered_set>

#include "frame.hpp"
#include "local_mapper.hpp"
#include "slam/loop/loop_closer.hpp"
#include "slam/odometry/wheel_odometry.hpp"
#include "slam/planes/manhattan.hpp"
#include "slam/rgbd/pose_optimizer.hpp"
#include "wheel_prior.hpp"

namespace slam::rgbd {

OmffOptions OmffOptions::from_feature_set(const std::string& features) {
  OmffOptions o;
  if (features == "points") {
    o.use_lines = o.use_planes = o.use_manhattan = false;
  } else if (features == "points,lines") {
    o.use_planes = o.use_manhattan = false;
  } else if (features == "points,lines,planes") {
    o.use_manhattan = false;
  } else if (features != "all") {
    throw std::invalid_argument("unknown feature set '" + features +
                                "' (points, points,lines, points,lines,planes, all)");
  }
  return o;
}

features::LineOptions OmffOptions::default_line_options() {
  features::LineOptions o;
  o.min_length_px = 30.0f;
  o.max_lines = 80;
  o.border_px = 10.0f;
  return o;
}

namespace internal {
namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;

double ms_since(double t0_ms) { return thread_cpu_ms() - t0_ms; }

// The landmarks of the local map, copied out of the map under its lock.
struct LocalPoint {
  map::Id id;
  Eigen::Vector3d p;
  map::Descriptor descriptor;
  Eigen::Vector3d normal;
  double min_d, max_d;
};
struct LocalLine {
  map::Id id;
  Eigen::Vector3d s, e;
  map::Descriptor descriptor;
};
struct LocalPlane {
  map::Id id;
  Eigen::Vector3d n;
  double d;
};
struct LocalMap {
  std::vector<LocalPoint> points;
  std::vector<LocalLine> lines;
  std::vector<LocalPlane> planes;
  int reference_points = 0;  // reference keyframe's points seen by >= 2 keyframes
  int reference_lines = 0;
};

// Matches of one frame: feature index -> landmark (index into LocalMap), -1 none.
struct Matches {
  std::vector<int> point;  // per keypoint
  std::vector<int> line;   // per segment
  std::vector<int> plane;  // per plane
  std::vector<map::Id> visible_points, visible_lines;
};

struct TrackResult {
  PoseResult pose;
  LocalMap local;  // what the matches index
  Matches matches;
  bool tracked = false;
  int constrained_directions = 0;
  bool manhattan_used = false;
};

class OmffSystem final : public System {
 public:
  OmffSystem(const OmffOptions& options, const api::Calibration& calibration, EstimateCallback on_estimate)
      : options_(options),
        calibration_(calibration),
        K_{calibration.camera.fx, calibration.camera.fy, calibration.camera.cx, calibration.camera.cy},
        builder_(options, calibration),
        map_(std::make_shared<map::Map>(
            map::PyramidInfo{static_cast<double>(options.orb.scale_factor), options.orb.num_levels})),
        mapper_(options, map_, K_),
        on_estimate_(std::move(on_estimate)),
        odometry_([&] {
          auto o = odometry::WheelOdometryOptions::from_calibration(calibration);
          o.keep_trajectory = false;
          return o;
        }()),
        odometry_track_(2.0, options.wheel_max_extrapolation_s) {
    T_camera_body_ = calibration.T_body_camera.inverse();
    if (options_.loop_closure) {
      loop::LoopCloserOptions lo;
      lo.synchronous = options_.synchronous;
      // The world is the first keyframe's camera; the body stands level there.
      lo.T_level_world = calibration.T_body_camera;
      lo.orb_features = options_.orb.num_features;
      lo.geometric_loops = options_.geometric_loops;
      lo.floor_loops = options_.floor_loops;
      loop_ = std::make_unique<loop::LoopCloser>(loop::shared_default_vocabulary(), calibration, lo);
      if (!options_.load_map.empty()) loop_->load_map(options_.load_map);
    } else if (!options_.load_map.empty()) {
      throw std::invalid_argument("omff: a map to load needs loop closure");
    }
  }
  ~OmffSystem() override {
    mapper_.finish();
    if (loop_) loop_->finish();
  }

  void push(const api::ImageFrame& frame) override;
  void push(const api::ImuSample& imu) override {
    if (options_.use_wheel_prior) odometry_.push(imu);
  }
  void push(const api::WheelSample& wheels) override {
    if (!options_.use_wheel_prior) return;
    // Samples further apart than the encoder's gap bound: the odometry spans the gap with a mean
    // twist, which is no measurement of the path (a kidnap: slam_run --gap).
    if (last_wheel_t_ && api::seconds_between(wheels.t, *last_wheel_t_) > kWheelGapS) wheel_gap_end_ = wheels.t;
    if (!last_wheel_t_ || wheels.t > *last_wheel_t_) last_wheel_t_ = wheels.t;
    odometry_track_.push(odometry_.push(wheels));
  }
  void finish() override {
    mapper_.finish();
    if (loop_) loop_->finish();
  }
  std::string name() const override { return "omff"; }
  void save_map(const std::string& path) const override {
    if (!loop_) System::save_map(path);
    loop_->save_map(path);
  }
  std::map<std::string, double> counters() const override {
    std::map<std::string, double> c;
    map_->read([&](const map::MapData& m) {
      c["map_keyframes"] = static_cast<double>(m.keyframes().size());
      c["map_points"] = static_cast<double>(m.points().size());
      c["map_lines"] = static_cast<double>(m.lines().size());
      c["map_planes"] = static_cast<double>(m.planes().size());
    });
    c["map_points_triangulated"] = static_cast<double>(mapper_.triangulated());
    if (loop_) c.merge(loop::to_counters(loop_->stats()));
    return c;
  }

 private:
  void emit(Estimate e, const Eigen::Isometry3d& T_cw);
  bool initialize(const Frame& f);
  LocalMap gather_local_map();
  Matches match(const Frame& f, const LocalMap& lm, const Eigen::Isometry3d& T_cw, float radius_px,
                std::optional<ManhattanMatch>* manhattan);
  PoseProblem make_problem(const Frame& f, const LocalMap& lm, const Matches& m,
                           const std::optional<ManhattanMatch>& manhattan, const std::optional<PosePrior>& prior);
  /// The pose prior of the frame: the wheel odometry's motion since the last frame when the
  /// wheels cover both frames, else the constant-velocity model. Sets *T_pred to the prediction.
  PosePrior predict(const std::optional<Eigen::Isometry3d>& odometry_now, Eigen::Isometry3d* T_pred,
                    bool* from_wheels) const;
  TrackResult track(const Frame& f, const Eigen::Isometry3d& T_cw_guess, const std::optional<PosePrior>& prior,
                    bool wheel_prior, std::vector<StageTime>* stages);
  /// Relocalization against the newest keyframes' points. With `T_cw_prior` (the wheel
  /// odometry's prediction through the loss) only a pose within `bounds` of it counts; without,
  /// the PnP inliers must not all lie on one plane (the off-plane rule, docs/loop.md).
  std::optional<Eigen::Isometry3d> relocalize(const Frame& f, const Eigen::Isometry3d* T_cw_prior,
                                              const loop::RelocalizationBounds& bounds);
  /// Relocalization against every keyframe of the run through the loop closer's database.
  /// With `T_cw_prior` (the wheel odometry's prediction, when it covered every frame since the
  /// loss) only places within `bounds` of it count.
  std::optional<loop::LoopRelocalization> relocalize_in_run(const Frame& f, const Eigen::Isometry3d* T_cw_prior,
                                                            const loop::RelocalizationBounds& bounds);
  /// The keyframe whose camera is nearest the camera `T_cw` (within kNearKeyframeM, optical
  /// axes within kNearKeyframeRad), or kNoId.
  map::Id nearest_keyframe(const Eigen::Isometry3d& T_cw, map::Id below = std::numeric_limits<map::Id>::max()) const;
  static constexpr double kNearKeyframeM = 1.5, kNearKeyframeRad = 0.8;
  bool need_keyframe(const Frame& f, const TrackResult& r, const LocalMap& lm) const;
  /// Inserts the keyframe and its new landmarks; returns its id (handed to local mapping by the
  /// caller once the frame's estimate is out, so that its time is not the frame's).
  map::Id create_keyframe(const Frame& f, const Eigen::Isometry3d& T_cw, const LocalMap& lm, const Matches& m,
                          const PoseResult& pose);
  void update_counters(const LocalMap& lm, const TrackResult& r);
  /// A map keyframe to the loop closer (when loop closure is on), after the frame's estimate.
  void hand_to_loop_closer(const Frame& f, const Eigen::Isometry3d& T_cw, map::Id keyframe, const api::ImageFrame& image);

  OmffOptions options_;
  api::Calibration calibration_;
  Pinhole K_;
  FrameBuilder builder_;
  std::shared_ptr<map::Map> map_;
  LocalMapper mapper_;
  EstimateCallback on_estimate_;
  Eigen::Isometry3d T_camera_body_;
  odometry::WheelOdometry odometry_;
  OdometryTrack odometry_track_;
  /// The odometry's pose at the frame of T_cw_last_ (none: the wheels did not cover it).
  std::optional<Eigen::Isometry3d> odometry_last_;
  static constexpr double kWheelGapS = 0.5;  // odometry::EncoderTwistOptions::max_dt_s
  std::optional<api::Time> last_wheel_t_, wheel_gap_end_;
  /// Since the last tracked frame: the predicted camera's travel (m) and turn (rad), and whether
  /// the wheels predicted every frame (else there is no prior for relocalization).
  double lost_travel_m_ = 0.0, lost_turn_rad_ = 0.0;
  bool lost_prior_ok_ = true;
  /// A loss that began blind (black frames: a covered lens), and the first frame since that
  /// could see: after kRemapAfterS of seeing without a relocalization, with the wheels' prior
  /// still tight, mapping goes on from the wheels' prediction (a new keyframe there).
  bool lost_blind_ = false;
  std::optional<api::Time> lost_seeing_since_;
  static constexpr double kRemapAfterS = 1.0;
  /// After mapping on from the wheels (the remap above), the map around the robot is new, built
  /// from their prediction, and not linked to what was mapped before the loss: every third
  /// tracked frame tries the map around the nearest keyframe from before the loss (ids below
  /// first_new_keyframe) for kReanchorWindowS, and re-anchors there (Estimate::relocalized)
  /// when it tracks within the bounds of the motion since the loss (else the robot would only
  /// come back into its old map through a loop closure).
  struct Reanchor {
    api::Time since;
    map::Id first_new_keyframe = map::kNoId;
    double travel_m = 0.0, turn_rad = 0.0;  // since the loss
    int frames = 0;
  };
  std::optional<Reanchor> reanchor_;
  static constexpr double kReanchorWindowS = 10.0;
  // The loop closer gets a frame at least this often while tracking, a keyframe or not (as
  // IMS's): a robot standing at a known place makes no keyframes, and the place it came back to
  // would get no chance to be recognized (od_spacious: no loop).
  std::optional<api::Time> last_loop_frame_t_;
  static constexpr double kLoopFrameIntervalS = 1.0;

  TrackingState state_ = TrackingState::kNotInitialized;
  std::optional<api::Time> last_t_;
  Eigen::Isometry3d T_cw_last_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d velocity_ = Eigen::Isometry3d::Identity();  // T_cw_k * T_cw_{k-1}^-1
  std::optional<Eigen::Isometry3d> T_wb_last_;
  std::optional<api::Time> T_wb_last_t_;
  map::Id reference_kf_ = map::kNoId;
  long frame_index_ = 0;
  long last_keyframe_frame_ = 0;
  std::optional<Eigen::Matrix3d> R_world_manhattan_;
  std::unique_ptr<loop::LoopCloser> loop_;  // null: loop closure off
};

void OmffSystem::emit(Estimate e, const Eigen::Isometry3d& T_cw) {
  e.T_world_camera = T_cw.inverse();
  e.T_world_body = e.T_world_camera * T_camera_body_;
  if (T_wb_last_ && T_wb_last_t_) {
    const double dt = api::seconds_between(e.t, *T_wb_last_t_);
    if (dt > 0.0) e.v_world_body_mps = (e.T_world_body.translation() - T_wb_last_->translation()) / dt;
  }
  if (e.state == TrackingState::kTracking || e.state == TrackingState::kLost) {
    T_wb_last_ = e.T_world_body;  // the tracker's own frame: a loop correction is no motion
    T_wb_last_t_ = e.t;
  }
  if (loop_) loop_->correct(&e);
  for (const auto& s : e.stages) e.frame_ms += s.ms;
  if (on_estimate_) on_estimate_(e);
}

bool OmffSystem::initialize(const Frame& f) {
  if (!f.has_depth) return false;
  const auto& mf = *f.features;
  int with_depth = 0, lines3d = 0;
  for (const auto& p : mf.points) with_depth += (p.depth_m > 0.0 && p.depth_m <= options_.close_depth_m) ? 1 : 0;
  for (const auto& l : mf.lines) lines3d += l.has_3d ? 1 : 0;
  const int planes = static_cast<int>(mf.planes.size());
  // A plane alone will do: on a bare floor it is all there is (docs/omff.md).
  const bool enough = with_depth >= 100 || (planes >= 1 && with_depth + 10 * lines3d + 50 * planes >= 50);
  if (!enough) return false;
  LocalMap empty;
  Matches none;
  none.point.assign(mf.points.size(), -1);
  none.line.assign(mf.lines.size(), -1);
  none.plane.assign(mf.planes.size(), -1);
  const map::Id kf = create_keyframe(f, Eigen::Isometry3d::Identity(), empty, none, PoseResult{});
  if (mf.R_camera_manhattan) {
    R_world_manhattan_ = *mf.R_camera_manhattan;  // world = this camera
    mapper_.set_world_manhattan(*R_world_manhattan_);
  }
  mapper_.insert(kf);
  return true;
}

LocalMap OmffSystem::gather_local_map() {
  LocalMap lm;
  map_->read([&](const map::MapData& m) {
    std::vector<map::Id> kfs;
    if (m.keyframe(reference_kf_)) {
      kfs = m.best_covisible(reference_kf_, static_cast<std::size_t>(options_.local_keyframes));
      kfs.push_back(reference_kf_);
    }
    // The newest keyframes too (the covisibility of a fresh keyframe may not be settled yet).
    int n = 0;
    for (auto it = m.keyframes().rbegin(); it != m.keyframes().rend() && n < 3; ++it, ++n) kfs.push_back(it->first);
    std::unordered_set<map::Id> seen;
    for (map::Id kf_id : kfs) {
      const map::KeyFrame* kf = m.keyframe(kf_id);
      if (!kf) continue;
      for (map::Id id : kf->point_ids) {
        if (id == map::kNoId || !seen.insert(id).second) continue;
        const map::MapPoint* p = m.point(id);
        if (!p) continue;
        lm.points.push_back({id, p->position_world_m, p->descriptor, p->normal_world, p->min_distance_m,
                             p->max_distance_m});
      }
      for (map::Id id : kf->line_ids) {
        if (id == map::kNoId || !seen.insert(id).second) continue;
        const map::MapLine* l = m.line(id);
        if (l) lm.lines.push_back({id, l->start_world_m, l->end_world_m, l->descriptor});
      }
      for (map::Id id : kf->plane_ids) {
        if (id == map::kNoId || !seen.insert(id).second) continue;
        const map::MapPlane* q = m.plane(id);
        if (q) lm.planes.push_back({id, q->normal_world, q->offset_m});
      }
    }
    if (const map::KeyFrame* ref = m.keyframe(reference_kf_)) {
      for (map::Id id : ref->point_ids) {
        const map::MapPoint* p = m.point(id);
        if (p && p->observations.size() >= 2) ++lm.reference_points;
      }
      for (map::Id id : ref->line_ids) lm.reference_lines += m.line(id) ? 1 : 0;
    }
  });
  return lm;
}

Matches OmffSystem::match(const Frame& f, const LocalMap& lm, const Eigen::Isometry3d& T_cw, float radius_px,
                          std::optional<ManhattanMatch>* manhattan) {
  Matches out;
  const auto& intr = calibration_.camera;
  const auto& pyr = builder_.pyramid();
  const Eigen::Vector3d center = T_cw.inverse().translation();
  // Points by projection.
  out.point.assign(f.orb.size(), -1);
  std::vector<features::ProjectionQuery> queries;
  std::vector<int> query_landmark;
  for (std::size_t i = 0; i < lm.points.size(); ++i) {
    const LocalPoint& p = lm.points[i];
    const Eigen::Vector3d pc = T_cw * p.p;
    if (pc.z() < 0.1) continue;
    const double u = K_.fx * pc.x() / pc.z() + K_.cx, v = K_.fy * pc.y() / pc.z() + K_.cy;
    if (u < 0 || v < 0 || u >= intr.width || v >= intr.height) continue;
    const Eigen::Vector3d ray = p.p - center;
    const double dist = ray.norm();
    if (dist < 0.8 * p.min_d || dist > 1.2 * p.max_d) continue;
    const double view_cos = ray.dot(p.normal) / dist;
    if (view_cos < 0.5) continue;
    features::ProjectionQuery q;
    q.uv = Eigen::Vector2f(static_cast<float>(u), static_cast<float>(v));
    q.descriptor = p.descriptor;
    q.predicted_octave = pyr.predict_octave(static_cast<float>(p.max_d), 0, static_cast<float>(dist));
    q.radius_factor = view_cos > 0.998 ? 1.0f : 1.5f;
    queries.push_back(q);
    query_landmark.push_back(static_cast<int>(i));
    out.visible_points.push_back(p.id);
  }
  features::ProjectionMatchOptions po;
  po.radius_px = radius_px;
  po.max_distance = options_.max_point_distance;
  const std::vector<int> idx = features::match_by_projection(queries, f.orb, f.grid, pyr, po);
  for (std::size_t q = 0; q < idx.size(); ++q) {
    if (idx[q] >= 0) out.point[static_cast<std::size_t>(idx[q])] = query_landmark[q];
  }

  // Lines: projected map segments against the frame's, by LBD and geometry.
  out.line.assign(f.lines.size(), -1);
  if (options_.use_lines && !lm.lines.empty() && f.lines.size() > 0) {
    features::LineFeatures projected;
    std::vector<int> line_landmark;
    for (std::size_t i = 0; i < lm.lines.size(); ++i) {
      const LocalLine& l = lm.lines[i];
      const Eigen::Vector3d a = T_cw * l.s, b = T_cw * l.e;
      if (a.z() < 0.1 || b.z() < 0.1) continue;
      features::LineSegment seg;
      seg.start = Eigen::Vector2f(static_cast<float>(K_.fx * a.x() / a.z() + K_.cx),
                                  static_cast<float>(K_.fy * a.y() / a.z() + K_.cy));
      seg.end = Eigen::Vector2f(static_cast<float>(K_.fx * b.x() / b.z() + K_.cx),
                                static_cast<float>(K_.fy * b.y() / b.z() + K_.cy));
      const Eigen::Vector2f mid = seg.midpoint();
      if (mid.x() < 0 || mid.y() < 0 || mid.x() >= intr.width || mid.y() >= intr.height) continue;
      projected.segments.push_back(seg);
      projected.descriptors.push_back(l.descriptor);
      line_landmark.push_back(static_cast<int>(i));
      out.visible_lines.push_back(l.id);
    }
    features::LineMatchOptions lo;
    lo.max_distance = options_.max_line_distance;
    lo.max_midpoint_distance_px = 4.0f * radius_px + 20.0f;
    for (const auto& mt : features::match_lines(projected, f.lines, lo)) {
      // Both projected endpoints must be near the observed infinite line.
      const auto& seg = projected.segments[static_cast<std::size_t>(mt.query_index)];
      const Eigen::Vector3f l = f.lines.segments[static_cast<std::size_t>(mt.train_index)].line_coefficients();
      const float d1 = std::abs(l.x() * seg.start.x() + l.y() * seg.start.y() + l.z());
      const float d2 = std::abs(l.x() * seg.end.x() + l.y() * seg.end.y() + l.z());
      if (std::max(d1, d2) > 2.0f * radius_px) continue;
      out.line[static_cast<std::size_t>(mt.train_index)] = line_landmark[static_cast<std::size_t>(mt.query_index)];
    }
  }

  // Planes: the map plane in the camera against each observed one, by normal and offset.
  out.plane.assign(f.planes.size(), -1);
  if (options_.use_planes) {
    std::vector<bool> taken(lm.planes.size(), false);
    for (std::size_t j = 0; j < f.planes.size(); ++j) {
      const auto& o = f.planes[j];
      double best = 1e9;
      int best_i = -1;
      for (std::size_t i = 0; i < lm.planes.size(); ++i) {
        if (taken[i]) continue;
        const Eigen::Vector3d nc = T_cw.linear() * lm.planes[i].n;
        const double dc = lm.planes[i].d - nc.dot(T_cw.translation());
        const double angle = std::acos(std::clamp(nc.dot(o.normal), -1.0, 1.0));
        const double dd = std::abs(dc - o.d_m);
        if (angle > options_.plane_max_angle_rad || dd > options_.plane_max_offset_m) continue;
        const double cost = angle / options_.plane_max_angle_rad + dd / options_.plane_max_offset_m;
        if (cost < best) {
          best = cost;
          best_i = static_cast<int>(i);
        }
      }
      if (best_i >= 0) {
        taken[static_cast<std::size_t>(best_i)] = true;
        out.plane[j] = best_i;
      }
    }
  }

  // Manhattan frame, relabelled to the predicted one.
  manhattan->reset();
  if (options_.use_manhattan && f.manhattan && R_world_manhattan_) {
    const Eigen::Matrix3d R_ref = T_cw.linear() * *R_world_manhattan_;
    const Eigen::Matrix3d R_obs = planes::closest_axis_relabelling(f.manhattan->R_camera_manhattan, R_ref);
    if (planes::rotation_angle_rad(R_obs, R_ref) < 0.2) {
      ManhattanMatch mm;
      mm.R_camera_manhattan = R_obs;
      mm.R_world_manhattan = *R_world_manhattan_;
      mm.sigma_rad = options_.manhattan_sigma_rad;
      *manhattan = mm;
    }
  }
  return out;
}

PoseProblem OmffSystem::make_problem(const Frame& f, const LocalMap& lm, const Matches& m,
                                     const std::optional<ManhattanMatch>& manhattan,
                                     const std::optional<PosePrior>& prior) {
  PoseProblem p;
  p.camera = {K_.fx, K_.fy, K_.cx, K_.cy};
  const auto& mf = *f.features;
  for (std::size_t i = 0; i < m.point.size(); ++i) {
    if (m.point[i] < 0) continue;
    PointMatch pm;
    pm.p_world_m = lm.points[static_cast<std::size_t>(m.point[i])].p;
    pm.uv_px = mf.points[i].uv_px;
    pm.sigma_px = options_.point_sigma_px * mf.points[i].scale;
    const double z = mf.points[i].depth_m;
    if (z > 0.0 && z <= options_.close_depth_m) {
      pm.depth_m = z;
      pm.depth_sigma_m = options_.depth_sigma_factor * options_.planes.noise.sigma_m(z);
    }
    p.points.push_back(pm);
  }
  for (std::size_t i = 0; i < m.line.size(); ++i) {
    if (m.line[i] < 0) continue;
    const LocalLine& l = lm.lines[static_cast<std::size_t>(m.line[i])];
    p.lines.push_back({l.s, l.e, mf.lines[i].coeffs, options_.line_sigma_px});
  }
  for (std::size_t j = 0; j < m.plane.size(); ++j) {
    if (m.plane[j] < 0) continue;
    const LocalPlane& q = lm.planes[static_cast<std::size_t>(m.plane[j])];
    p.planes.push_back({q.n, q.d, mf.planes[j].normal_camera, mf.planes[j].offset_m, mf.planes[j].information});
  }
  p.manhattan = manhattan;
  p.prior = prior;
  return p;
}

int constrained_directions(const Mat6& info_block, const Eigen::Vector3d& t_cw, double threshold) {
  // In the camera's own perturbation coordinates: the pose block's rotation turns about the
  // world origin, which would mix ever more translation into it as the camera drives away.
  // Scale-free enough there: translation in m, rotation in rad, one threshold for both.
  Eigen::SelfAdjointEigenSolver<Mat6> es(camera_frame_information(info_block, t_cw));
  int n = 0;
  for (int i = 0; i < 6; ++i) n += es.eigenvalues()(i) >= threshold ? 1 : 0;
  return n;
}

PosePrior OmffSystem::predict(const std::optional<Eigen::Isometry3d>& odometry_now, Eigen::Isometry3d* T_pred,
                              bool* from_wheels) const {
  PosePrior prior;
  *from_wheels = options_.use_wheel_prior && odometry_now && odometry_last_;
  if (*from_wheels) {
    // T_world_body_k = T_world_body_k-1 * delta, delta from the odometry.
    const Eigen::Isometry3d delta = odometry_last_->inverse() * *odometry_now;
    const Eigen::Isometry3d& T_body_camera = calibration_.T_body_camera;
    const Eigen::Isometry3d T_wc = T_cw_last_.inverse() * T_camera_body_ * delta * T_body_camera;
    *T_pred = T_wc.inverse();
    prior.information = camera_prior_information(body_motion_information(delta, options_.wheel_noise), T_body_camera,
                                                 T_pred->translation());
  } else {
    *T_pred = velocity_ * T_cw_last_;
    prior.information.setZero();
    prior.information.diagonal() << Eigen::Vector3d::Constant(1.0 / (options_.prior_sigma_m * options_.prior_sigma_m)),
        Eigen::Vector3d::Constant(1.0 / (options_.prior_sigma_rad * options_.prior_sigma_rad));
  }
  prior.T_camera_world = *T_pred;
  return prior;
}

TrackResult OmffSystem::track(const Frame& f, const Eigen::Isometry3d& T_guess, const std::optional<PosePrior>& prior,
                              bool wheel_prior, std::vector<StageTime>* stages) {
  TrackResult r;
  double t0 = thread_cpu_ms();
  LocalMap lm = gather_local_map();
  std::optional<ManhattanMatch> manhattan;
  Matches m = match(f, lm, T_guess, options_.search_radius_px, &manhattan);
  double match_ms = ms_since(t0);
  t0 = thread_cpu_ms();
  PoseOptimizerOptions coarse = options_.pose;
  coarse.rounds = 2;
  PoseResult pr = optimize_pose(make_problem(f, lm, m, manhattan, prior), T_guess, coarse);
  double opt_ms = ms_since(t0);
  // Second pass from the refined pose with a narrow window.
  t0 = thread_cpu_ms();
  m = match(f, lm, pr.T_camera_world, options_.refine_radius_px, &manhattan);
  match_ms += ms_since(t0);
  t0 = thread_cpu_ms();
  r.pose = optimize_pose(make_problem(f, lm, m, manhattan, prior), pr.T_camera_world, options_.pose);
  opt_ms += ms_since(t0);
  stages->push_back({"match", match_ms});
  stages->push_back({"pose_opt", opt_ms});

  // Drop the outlier matches.
  std::size_t k = 0;
  for (auto& v : m.point) {
    if (v >= 0 && !r.pose.point_inlier[k++]) v = -1;
  }
  k = 0;
  for (auto& v : m.line) {
    if (v >= 0 && !r.pose.line_inlier[k++]) v = -1;
  }
  k = 0;
  for (auto& v : m.plane) {
    if (v >= 0 && !r.pose.plane_inlier[k++]) v = -1;
  }
  r.manhattan_used = manhattan.has_value() && r.pose.manhattan_inlier;
  r.constrained_directions = constrained_directions(r.pose.visual_information, r.pose.T_camera_world.translation(),
                                                    options_.min_constraint_information);
  // The pose is known when the camera fixes it, or fixes enough of it for the wheels to carry
  // the rest; the constant-velocity model is a guess, never a measurement (a floor plane alone
  // would accept any position on the floor).
  // The structure path is for frames where points starve: in a textured frame, failing points
  // mean a failed pose (a wrong prediction can still line up the walls).
  const bool structure = static_cast<int>(f.orb.size()) < options_.structure_tracking_max_keypoints;
  r.tracked = r.pose.point_inliers >= options_.min_point_inliers ||
              (structure && (r.constrained_directions >= 6 ||
                             (wheel_prior && r.constrained_directions >= options_.min_constrained_directions)));
  r.matches = std::move(m);
  r.local = std::move(lm);
  return r;
}

std::optional<Eigen::Isometry3d> OmffSystem::relocalize(const Frame& f, const Eigen::Isometry3d* T_cw_prior,
                                                        const loop::RelocalizationBounds& bounds) {
  if (f.orb.size() < 20) return std::nullopt;
  struct Candidate {
    std::vector<map::Descriptor> descriptors;
    std::vector<Eigen::Vector3d> positions;
  };
  std::vector<Candidate> candidates;
  map_->read([&](const map::MapData& m) {
    int n = 0;
    for (auto it = m.keyframes().rbegin(); it != m.keyframes().rend() && n < options_.relocalization_keyframes;
         ++it, ++n) {
      const map::KeyFrame& kf = it->second;
      Candidate c;
      for (std::size_t i = 0; i < kf.point_ids.size(); ++i) {
        const map::MapPoint* p = m.point(kf.point_ids[i]);
        if (!p) continue;
        c.descriptors.push_back(p->descriptor);
        c.positions.push_back(p->position_world_m);
      }
      if (c.descriptors.size() >= 20) candidates.push_back(std::move(c));
    }
  });
  features::MatchOptions mo;
  mo.max_distance = 50;
  mo.ratio = 0.75f;
  const cv::Matx33d K(K_.fx, 0, K_.cx, 0, K_.fy, K_.cy, 0, 0, 1);
  const auto& mf = *f.features;
  for (const auto& c : candidates) {
    const auto matches = features::match_descriptors(f.orb.descriptors, c.descriptors, mo);
    if (matches.size() < 20) continue;
    std::vector<cv::Point3d> object;
    std::vector<cv::Point2d> image;
    for (const auto& mt : matches) {
      const Eigen::Vector3d& P = c.positions[static_cast<std::size_t>(mt.train_index)];
      const Eigen::Vector2d& uv = mf.points[static_cast<std::size_t>(mt.query_index)].uv_px;
      object.emplace_back(P.x(), P.y(), P.z());
      image.emplace_back(uv.x(), uv.y());
    }
    cv::Mat rvec, tvec;
    std::vector<int> inliers;
    if (!cv::solvePnPRansac(object, image, K, cv::noArray(), rvec, tvec, false, 200, 4.0f, 0.99, inliers,
                            cv::SOLVEPNP_EPNP) ||
        static_cast<int>(inliers.size()) < 15) {
      continue;
    }
    cv::Matx33d Rcv;
    cv::Rodrigues(rvec, Rcv);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) T.linear()(i, j) = Rcv(i, j);
      T.translation()[i] = tvec.at<double>(i);
    }
    PoseProblem p;
    p.camera = {K_.fx, K_.fy, K_.cx, K_.cy};
    for (int i : inliers) {
      const auto& mt = matches[static_cast<std::size_t>(i)];
      const auto& kp = mf.points[static_cast<std::size_t>(mt.query_index)];
      p.points.push_back({c.positions[static_cast<std::size_t>(mt.train_index)], kp.uv_px,
                          options_.point_sigma_px * kp.scale});
    }
    const PoseResult pr = optimize_pose(p, T, options_.pose);
    if (pr.point_inliers < 15) continue;
    if (T_cw_prior) {
      if (!loop::offset_within(*T_cw_prior * pr.T_camera_world.inverse(), bounds.max_distance_m, bounds.max_rotation_rad)) {
        continue;
      }
    } else {
      // No prior: a view of one plane only (a tiled floor) fits its look-alikes as well.
      std::vector<Eigen::Vector3d> inlier_points;
      for (std::size_t i = 0; i < p.points.size() && i < pr.point_inlier.size(); ++i) {
        if (pr.point_inlier[i]) inlier_points.push_back(p.points[i].p_world_m);
      }
      const loop::LoopDetectorOptions rule;  // the loop closer's relocalization rule
      if (loop::count_off_plane_points(inlier_points, rule.plane_threshold_m, rule.off_plane_distance_m) <
          rule.relocalization_min_off_plane_inliers) {
        continue;
      }
    }
    return pr.T_camera_world;
  }
  return std::nullopt;
}

std::optional<loop::LoopRelocalization> OmffSystem::relocalize_in_run(const Frame& f,
                                                                     const Eigen::Isometry3d* T_cw_prior,
                                                                     const loop::RelocalizationBounds& bounds) {
  auto found = T_cw_prior ? loop_->relocalize(f.t, f.features, T_cw_prior->inverse(), bounds)
                          : loop_->relocalize(f.t, f.features);
  if (!found) return std::nullopt;
  // A frame the loop closer got without a map keyframe (kLoopFrameIntervalS): the local map is
  // that of the map keyframe nearest the place found, if one is near.
  if (found->match_source_id == map::kNoId) found->match_source_id = nearest_keyframe(found->T_world_camera.inverse());
  bool known = false;
  map_->read([&](const map::MapData& m) { known = m.keyframe(found->match_source_id) != nullptr; });
  if (!known) return std::nullopt;  // culled since
  return found;
}

map::Id OmffSystem::nearest_keyframe(const Eigen::Isometry3d& T_cw, map::Id below) const {
  const Eigen::Isometry3d T_wc = T_cw.inverse();
  map::Id best = map::kNoId;
  double best_d = kNearKeyframeM;
  map_->read([&](const map::MapData& m) {
    for (const auto& [id, kf] : m.keyframes()) {
      if (id >= below) continue;
      const double d = (kf.T_world_camera.translation() - T_wc.translation()).norm();
      const double cos_axis = kf.T_world_camera.linear().col(2).dot(T_wc.linear().col(2));
      if (d <= best_d && cos_axis >= std::cos(kNearKeyframeRad)) {
        best_d = d;
        best = id;
      }
    }
  });
  return best;
}

bool OmffSystem::need_keyframe(const Frame& f, const TrackResult& r, const LocalMap& lm) const {
  if (!f.has_depth) return false;  // nothing new to put in the map
  const long since = frame_index_ - last_keyframe_frame_;
  const bool idle = mapper_.idle();
  if (!options_.synchronous && mapper_.queued() >= 3) return false;
  const auto& mf = *f.features;
  int close_tracked = 0, close_untracked = 0;
  for (std::size_t i = 0; i < mf.points.size(); ++i) {
    const double z = mf.points[i].depth_m;
    if (z <= 0.0 || z > options_.close_depth_m) continue;
    (r.matches.point[i] >= 0 ? close_tracked : close_untracked)++;
  }
  const bool need_close = close_tracked < 100 && close_untracked > 70;
  const int tracked = r.pose.point_inliers;
  const bool c1a = since >= options_.max_frames_between_keyframes;
  const bool c1b = idle;
  const bool c1c = tracked < 0.25 * lm.reference_points || need_close;
  const bool c2 = (tracked < options_.keyframe_ref_ratio * lm.reference_points || need_close) && tracked > 15;
  if ((c1a || c1b || c1c) && c2) return true;
  // Where points starve, new structure (lines, planes) calls for a keyframe too.
  if (tracked <= 15 && since >= 5 && (c1a || c1b)) {
    int new_lines = 0, new_planes = 0;
    for (std::size_t i = 0; i < mf.lines.size(); ++i) new_lines += (mf.lines[i].has_3d && r.matches.line[i] < 0);
    for (std::size_t j = 0; j < mf.planes.size(); ++j) new_planes += r.matches.plane[j] < 0;
    const bool lines_drop = r.pose.line_inliers < options_.keyframe_ref_ratio * lm.reference_lines;
    return new_planes > 0 || new_lines >= 3 || lines_drop || c1a;
  }
  return false;
}

map::Id OmffSystem::create_keyframe(const Frame& f, const Eigen::Isometry3d& T_cw, const LocalMap& lm,
                                    const Matches& m, const PoseResult&) {
  const Eigen::Isometry3d T_wc = T_cw.inverse();
  const auto& mf = *f.features;
  const geometry::PinholeCamera ideal([&] {
    api::CameraIntrinsics k = calibration_.camera;
    k.distortion.clear();
    return k;
  }());
  map::Id id = map_->write([&](map::MapData& md) {
    map::KeyFrame kf;
    kf.t = f.t;
    kf.T_world_camera = T_wc;
    kf.features = f.features;
    kf.fixed = md.keyframes().empty();
    kf.point_ids.assign(mf.points.size(), map::kNoId);
    kf.line_ids.assign(mf.lines.size(), map::kNoId);
    kf.plane_ids.assign(mf.planes.size(), map::kNoId);
    for (std::size_t i = 0; i < m.point.size(); ++i) {
      if (m.point[i] >= 0) kf.point_ids[i] = lm.points[static_cast<std::size_t>(m.point[i])].id;
    }
    for (std::size_t i = 0; i < m.line.size(); ++i) {
      if (m.line[i] >= 0) kf.line_ids[i] = lm.lines[static_cast<std::size_t>(m.line[i])].id;
    }
    for (std::size_t j = 0; j < m.plane.size(); ++j) {
      if (m.plane[j] >= 0) kf.plane_ids[j] = lm.planes[static_cast<std::size_t>(m.plane[j])].id;
    }
    const map::Id kf_id = md.add_keyframe(std::move(kf));
    const map::KeyFrame& k = *md.keyframe(kf_id);
    std::vector<map::Id> touched;
    // New points from depth where the keypoint is not matched.
    for (std::size_t i = 0; i < mf.points.size(); ++i) {
      if (k.point_ids[i] != map::kNoId) {
        touched.push_back(k.point_ids[i]);
        continue;
      }
      const double z = mf.points[i].depth_m;
      if (z <= 0.0 || z > options_.close_depth_m) continue;
      map::MapPoint p;
      p.position_world_m = T_wc * ideal.unproject(mf.points[i].uv_px, z);
      p.descriptor = mf.point_descriptors[i];
      const map::Id pid = md.add_point(std::move(p));
      md.add_point_observation(kf_id, pid, static_cast<int>(i));
      touched.push_back(pid);
    }
    for (std::size_t i = 0; i < mf.lines.size(); ++i) {
      if (k.line_ids[i] != map::kNoId || !mf.lines[i].has_3d) continue;
      map::MapLine l;
      l.start_world_m = T_wc * mf.lines[i].start_camera_m;
      l.end_world_m = T_wc * mf.lines[i].end_camera_m;
      l.descriptor = mf.line_descriptors[i];
      const map::Id lid = md.add_line(std::move(l));
      md.add_line_observation(kf_id, lid, static_cast<int>(i));
    }
    for (std::size_t j = 0; j < mf.planes.size(); ++j) {
      if (k.plane_ids[j] != map::kNoId) continue;
      map::MapPlane q;
      q.normal_world = T_wc.linear() * mf.planes[j].normal_camera;
      q.offset_m = mf.planes[j].offset_m - q.normal_world.dot(T_wc.translation());
      const map::Id qid = md.add_plane(std::move(q));
      md.add_plane_observation(kf_id, qid, static_cast<int>(j));
    }
    for (map::Id pid : touched) md.update_point(pid);
    md.update_covisibility(kf_id);
    return kf_id;
  });
  reference_kf_ = id;
  last_keyframe_frame_ = frame_index_;
  return id;
}

void OmffSystem::update_counters(const LocalMap& lm, const TrackResult& r) {
  map_->write([&](map::MapData& md) {
    for (map::Id id : r.matches.visible_points) {
      if (map::MapPoint* p = md.point(id)) ++p->visible;
    }
    for (map::Id id : r.matches.visible_lines) {
      if (map::MapLine* l = md.line(id)) ++l->visible;
    }
    std::unordered_map<map::Id, int> shared;
    for (int v : r.matches.point) {
      if (v < 0) continue;
      if (map::MapPoint* p = md.point(lm.points[static_cast<std::size_t>(v)].id)) {
        ++p->found;
        for (const auto& obs : p->observations) ++shared[obs.first];
      }
    }
    for (int v : r.matches.line) {
      if (v < 0) continue;
      if (map::MapLine* l = md.line(lm.lines[static_cast<std::size_t>(v)].id)) {
        ++l->found;
        for (const auto& obs : l->observations) ++shared[obs.first];
      }
    }
    for (int v : r.matches.plane) {
      if (v < 0) continue;
      if (map::MapPlane* q = md.plane(lm.planes[static_cast<std::size_t>(v)].id)) {
        for (const auto& obs : q->observations) ++shared[obs.first];
      }
    }
    // The reference keyframe: the one sharing most landmarks with this frame.
    int best = 0;
    for (const auto& [kf, n] : shared) {
      if (n > best && md.keyframe(kf)) {
        best = n;
        reference_kf_ = kf;
      }
    }
    if (!md.keyframe(reference_kf_)) reference_kf_ = md.last_keyframe_id();
  });
}

void OmffSystem::push(const api::ImageFrame& image) {
  Estimate e;
  e.t = image.t;
  e.state = state_;
  const auto& K = calibration_.camera;
  // Input checks: a bad stamp or a color image of another size skips the frame.
  if (last_t_ && image.t <= *last_t_) {
    e.issues |= kIssueBadTimestamp;
    emit(e, T_cw_last_);
    return;
  }
  if (image.color.empty() || image.color.width != K.width || image.color.height != K.height ||
      !(image.color.format == api::PixelFormat::kRgb8 || image.color.format == api::PixelFormat::kBgr8 ||
        image.color.format == api::PixelFormat::kMono8) ||
      !image.color.data || image.color.data->size() < image.color.step * static_cast<std::size_t>(image.color.height)) {
    e.issues |= kIssueSizeMismatch;
    emit(e, T_cw_last_);
    return;
  }
  const std::optional<api::Time> previous_t = last_t_;
  last_t_ = image.t;
  ++frame_index_;

  Frame f = builder_.build(image, &e.stages);
  e.issues |= f.issues;
  const auto& mf = *f.features;
  e.features.points = static_cast<int>(mf.points.size());
  e.features.lines = static_cast<int>(mf.lines.size());
  e.features.planes = static_cast<int>(mf.planes.size());
  e.features.manhattan = mf.R_camera_manhattan.has_value();

  if (state_ == TrackingState::kNotInitialized) {
    const bool initialized = initialize(f);
    if (initialized) {
      state_ = TrackingState::kTracking;
      T_cw_last_ = Eigen::Isometry3d::Identity();
      odometry_last_ = options_.use_wheel_prior ? odometry_track_.at(image.t) : std::nullopt;
      e.keyframe = true;
    } else {
      e.issues |= kIssueInitFailed;
    }
    e.state = state_;
    emit(e, T_cw_last_);
    // The first keyframe is the start of the run: the place a looped run comes back to.
    if (initialized) hand_to_loop_closer(f, T_cw_last_, reference_kf_, image);
    return;
  }

  const std::optional<Eigen::Isometry3d> odometry_now =
      options_.use_wheel_prior ? odometry_track_.at(image.t) : std::nullopt;
  // A wheel gap since the last frame: no wheel prediction over it.
  const bool wheel_gap = wheel_gap_end_ && previous_t && *wheel_gap_end_ > *previous_t;
  if (wheel_gap) odometry_last_.reset();
  Eigen::Isometry3d T_pred;
  bool wheel_prior = false;
  const PosePrior prior = predict(odometry_now, &T_pred, &wheel_prior);
  odometry_last_ = odometry_now;
  // The motion predicted since the last tracked frame, for the relocalization prior's bounds.
  if (state_ == TrackingState::kTracking) {
    lost_travel_m_ = lost_turn_rad_ = 0.0;
    lost_prior_ok_ = true;
    lost_blind_ = false;
    lost_seeing_since_.reset();
  }
  lost_prior_ok_ = lost_prior_ok_ && wheel_prior;
  lost_travel_m_ += (T_pred.inverse().translation() - T_cw_last_.inverse().translation()).norm();
  lost_turn_rad_ += Eigen::AngleAxisd(T_pred.linear() * T_cw_last_.linear().transpose()).angle();
  if (f.issues & kIssueBlackImage) {
    // Nothing to see: the pose is the prediction and the map is left alone.
    state_ = TrackingState::kLost;
    lost_blind_ = true;
    lost_seeing_since_.reset();
    T_cw_last_ = T_pred;
    e.state = state_;
    emit(e, T_pred);
    return;
  }
  const bool was_lost = state_ == TrackingState::kLost;
  map::Id new_keyframe = map::kNoId;
  bool from_relocalization = false;
  std::optional<loop::LoopRelocalization> map_at_relocalization;
  TrackResult r = track(f, T_pred, prior, wheel_prior, &e.stages);
  if (!r.tracked && was_lost) {
    const double t0 = thread_cpu_ms();
    // The wheels' prediction is the prior when they predicted every frame since the loss; its
    // bounds grow with the motion since.
    const Eigen::Isometry3d* reloc_prior = lost_prior_ok_ ? &T_pred : nullptr;
    const loop::RelocalizationBounds bounds = loop::relocalization_bounds(lost_travel_m_, lost_turn_rad_);
    const auto within_bounds = [&](const Eigen::Isometry3d& T_cw_found) {
      return loop::offset_within(T_pred * T_cw_found.inverse(), bounds.max_distance_m, bounds.max_rotation_rad);
    };
    if (reloc_prior) {
      // The wheels carried the pose through the loss: track from their prediction against the
      // map around the keyframe nearest to it (the place may have been mapped long ago, outside
      // the local map). Matching by projection in the tracker's narrow window finds the place
      // the prediction points at, not a look-alike a floor tile away.
      const map::Id near = nearest_keyframe(T_pred);
      if (near != map::kNoId && near != reference_kf_) {
        const map::Id reference = reference_kf_;
        reference_kf_ = near;
        TrackResult rr = track(f, T_pred, prior, wheel_prior, &e.stages);
        if (rr.tracked && rr.pose.point_inliers >= options_.relocalization_min_inliers &&
            within_bounds(rr.pose.T_camera_world)) {
          r = std::move(rr);
          from_relocalization = true;
        } else {
          reference_kf_ = reference;
        }
      }
    }
    std::optional<Eigen::Isometry3d> T_found;
    if (!from_relocalization) T_found = relocalize(f, reloc_prior, bounds);
    if (auto T = T_found) {
      TrackResult rr = track(f, *T, std::nullopt, false, &e.stages);
      if (rr.tracked && rr.pose.point_inliers >= options_.relocalization_min_inliers &&
          (!reloc_prior || within_bounds(rr.pose.T_camera_world))) {
        r = std::move(rr);
        from_relocalization = true;
      }
    }
    if (!from_relocalization && loop_) {
      // Not near the newest keyframes: anywhere in the run.
      if (auto found = relocalize_in_run(f, reloc_prior, bounds)) {
        const map::Id reference = reference_kf_;
        reference_kf_ = found->match_source_id;  // the local map around the place found
        TrackResult rr = track(f, found->T_world_camera.inverse(), std::nullopt, false, &e.stages);
        if (rr.tracked && rr.pose.point_inliers >= options_.relocalization_min_inliers &&
            (!reloc_prior || within_bounds(rr.pose.T_camera_world))) {
          r = std::move(rr);
          from_relocalization = true;
          loop_->accept_relocalization(*found, f.t, r.pose.T_camera_world.inverse());
        } else {
          reference_kf_ = reference;
          // The place is verified (PnP guided by the wheels' prior, within its bounds) but
          // the map points there do not track: seen from 0.4-0.5 m behind a keyframe the floor's
          // landmarks fall short of 30 inliers (in_ge_quad: 6-14) while the loop closer's
          // keyframes give 36-46 PnP inliers. Map on from the verified pose (below).
          if (reloc_prior && within_bounds(found->T_world_camera.inverse())) map_at_relocalization = found;
        }
      }
    }
    e.stages.push_back({"relocalization", ms_since(t0)});
    if (from_relocalization) reanchor_.reset();
  }
  if (reanchor_ && r.tracked && !was_lost) {
    const Eigen::Isometry3d step = r.pose.T_camera_world * T_cw_last_.inverse();
    reanchor_->travel_m += step.translation().norm();
    reanchor_->turn_rad += Eigen::AngleAxisd(step.linear()).angle();
    if (api::seconds_between(f.t, reanchor_->since) > kReanchorWindowS) {
      reanchor_.reset();  // no mapped place in sight: a loop closure may still find it
    } else if (reanchor_->frames++ % 3 == 0) {
      const map::Id near = nearest_keyframe(r.pose.T_camera_world, reanchor_->first_new_keyframe);
      if (near != map::kNoId) {
        const double t0 = thread_cpu_ms();
        const loop::RelocalizationBounds bounds = loop::relocalization_bounds(reanchor_->travel_m, reanchor_->turn_rad);
        const map::Id reference = reference_kf_;
        reference_kf_ = near;
        TrackResult rr = track(f, r.pose.T_camera_world, prior, wheel_prior, &e.stages);
        if (rr.tracked && rr.pose.point_inliers >= options_.relocalization_min_inliers &&
            loop::offset_within(r.pose.T_camera_world * rr.pose.T_camera_world.inverse(), bounds.max_distance_m,
                                bounds.max_rotation_rad)) {
          r = std::move(rr);
          e.relocalized = true;
          reanchor_.reset();
        } else {
          reference_kf_ = reference;
        }
        e.stages.push_back({"reanchor", ms_since(t0)});
      }
    }
  }
  e.features.point_matches = r.pose.point_inliers;
  e.features.line_matches = r.pose.line_inliers;
  e.features.plane_matches = r.pose.plane_inliers;
  if (r.pose.point_inliers < options_.min_point_inliers) e.issues |= kIssueFewFeatures;
  if (r.tracked && r.constrained_directions < 6 && r.pose.point_inliers < options_.min_point_inliers) {
    e.issues |= kIssueWheelAided;
  }

  Eigen::Isometry3d T_cw = r.pose.T_camera_world;
  if (r.tracked) {
    const LocalMap& lm = r.local;
    update_counters(lm, r);
    if (!R_world_manhattan_ && r.manhattan_used == false && mf.R_camera_manhattan && options_.use_manhattan) {
      R_world_manhattan_ = T_cw.linear().transpose() * *mf.R_camera_manhattan;
      mapper_.set_world_manhattan(*R_world_manhattan_);
    }
    if (was_lost) e.relocalized = true;
    state_ = TrackingState::kTracking;
    // After a relocalization the last pose was a stale prediction: start again from rest.
    velocity_ = from_relocalization ? Eigen::Isometry3d::Identity() : T_cw * T_cw_last_.inverse();
    if (need_keyframe(f, r, lm)) {
      const double t0 = thread_cpu_ms();
      new_keyframe = create_keyframe(f, T_cw, lm, r.matches, r.pose);
      e.keyframe = true;
      e.stages.push_back({"keyframe", ms_since(t0)});
    }
  } else {
    state_ = TrackingState::kLost;
    // A failed track is no measurement: after a blind spell the wheels' prediction is the pose.
    if (!(r.pose.point_inliers + r.pose.line_inliers + r.pose.plane_inliers > 0) || (lost_blind_ && wheel_prior)) {
      T_cw = T_pred;
    }
    if (!lost_seeing_since_) lost_seeing_since_ = f.t;
    // After a blind spell, no mapped place in sight for kRemapAfterS: while the wheels' prior is
    // still tight (the bounds below their cap), map on from their prediction, as IMS tracks on
    // from its own (else the robot would stand lost until it drives back near a keyframe:
    // 27-77 s after a 3 s cover, bench/RESULTS.md). Not a relocalization: the pose is the
    // prediction, the new keyframe's landmarks are placed from it.
    //
    // Or, sooner, where the loop closer verified a mapped place that the map points could not
    // track (map_at_relocalization): map on from the verified pose, a relocalization.
    const loop::RelocalizationBounds b = loop::relocalization_bounds(lost_travel_m_, lost_turn_rad_);
    const bool remap_from_wheels = lost_blind_ && lost_prior_ok_ && wheel_prior &&
                                   api::seconds_between(f.t, *lost_seeing_since_) >= kRemapAfterS &&
                                   b.max_distance_m < loop::RelocalizationBounds{}.max_distance_m;
    if ((map_at_relocalization || remap_from_wheels) && f.has_depth) {
      int with_depth = 0;
      for (const auto& p : mf.points) with_depth += (p.depth_m > 0.0 && p.depth_m <= options_.close_depth_m) ? 1 : 0;
      if (with_depth >= 100 || !mf.planes.empty()) {
        LocalMap empty;
        Matches none;
        none.point.assign(mf.points.size(), -1);
        none.line.assign(mf.lines.size(), -1);
        none.plane.assign(mf.planes.size(), -1);
        T_cw = map_at_relocalization ? map_at_relocalization->T_world_camera.inverse() : T_pred;
        new_keyframe = create_keyframe(f, T_cw, empty, none, PoseResult{});
        // Either way the map here is new: link it to the old one when it tracks there.
        reanchor_ = Reanchor{f.t, new_keyframe, lost_travel_m_, lost_turn_rad_, 0};
        e.keyframe = true;
        if (map_at_relocalization) {
          loop_->accept_relocalization(*map_at_relocalization, f.t, T_cw.inverse());
          e.relocalized = true;
        } else {
          e.issues |= kIssueWheelAided;
        }
        state_ = TrackingState::kTracking;
        velocity_ = Eigen::Isometry3d::Identity();
      }
    }
  }
  T_cw_last_ = T_cw;
  e.state = state_;
  emit(e, T_cw);
  if (new_keyframe != map::kNoId) {
    mapper_.insert(new_keyframe);
    hand_to_loop_closer(f, T_cw, new_keyframe, image);
  } else if (state_ == TrackingState::kTracking && !(e.issues & kIssueWheelAided) && last_loop_frame_t_ &&
             api::seconds_between(f.t, *last_loop_frame_t_) >= kLoopFrameIntervalS) {
    // No map keyframe behind it (source_id kNoId): it can close loops, and relocalization
    // refuses it as a match (the map must still have the matched keyframe).
    hand_to_loop_closer(f, T_cw, map::kNoId, image);
  }
}

void OmffSystem::hand_to_loop_closer(const Frame& f, const Eigen::Isometry3d& T_cw, map::Id keyframe,
                                     const api::ImageFrame& image) {
  if (!loop_) return;
  loop::LoopKeyFrameInput kf;
  kf.t = f.t;
  kf.T_world_camera = T_cw.inverse();
  kf.features = f.features;
  // The images too (shared pixels): the loop thread samples the depth and the colour for the
  // geometric and floor-texture cues.
  if (f.has_depth) kf.image.depth = image.depth;
  kf.image.color = image.color;
  kf.source_id = keyframe;
  loop_->add_keyframe(std::move(kf));
  last_loop_frame_t_ = f.t;
}

}  // namespace
}  // namespace internal

std::unique_ptr<System> create_omff_system(const OmffOptions& options, const api::Calibration& calibration,
                                           EstimateCallback on_estimate) {
  if (calibration.camera.width <= 0 || calibration.camera.height <= 0 || calibration.camera.fx <= 0 ||
      calibration.camera.fy <= 0) {
    throw std::invalid_argument("omff: the calibration's camera has no usable intrinsics");
  }
  return std::make_unique<internal::OmffSystem>(options, calibration, std::move(on_estimate));
}

}  // namespace slam::rgbd
