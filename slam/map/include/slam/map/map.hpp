#pragma once
/// @file
/// The OMFF-SLAM map: keyframes with their features, map points, map lines (3D endpoints), map
/// planes (Hesse form in world), the covisibility graph between keyframes, and the culling of
/// bad landmarks and redundant keyframes (ORB-SLAM2's rules).
///
/// Threads: `MapData` is plain data with no locking; `Map` wraps one MapData behind a mutex and
/// hands it out for the duration of a callback (`read`, `write`). Tracking and local mapping copy
/// what they need under the lock, work on the copies, and write results back under the lock, so
/// the lock is held briefly. Frames: T_world_camera maps camera points to world points; the
/// world frame is the camera frame of the first keyframe. Planes: n . x + d = 0 with |n| = 1.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <bit>
#include <cstdint>
#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <unordered_map>
#include <vector>

#include "api/time.hpp"

namespace slam::map {

using Id = std::int64_t;
inline constexpr Id kNoId = -1;

/// A 256-bit binary descriptor (ORB's steered BRIEF, binary LBD); the same type as
/// slam::features::Descriptor, without depending on that library.
using Descriptor = std::array<std::uint8_t, 32>;
/// Hamming distance (0..256).
inline int hamming(const Descriptor& a, const Descriptor& b) {
  int d = 0;
  for (std::size_t i = 0; i < 32; i += 8) {
    std::uint64_t x;
    std::uint64_t y;
    std::memcpy(&x, a.data() + i, 8);
    std::memcpy(&y, b.data() + i, 8);
    d += std::popcount(x ^ y);
  }
  return d;
}
/// The descriptor with the least median distance to the others (ORB-SLAM's representative).
Descriptor representative(const std::vector<Descriptor>& descriptors);

/// One point feature of a frame, in undistorted pixel coordinates.
struct KeyPointObs {
  Eigen::Vector2d uv_px = Eigen::Vector2d::Zero();
  int octave = 0;
  double scale = 1.0;    ///< pyramid scale factor of the octave (1 at octave 0)
  double depth_m = 0.0;  ///< depth at the keypoint (m); 0 = none
};

/// One line segment of a frame, in undistorted pixel coordinates.
struct LineObs {
  Eigen::Vector2d start_px = Eigen::Vector2d::Zero();
  Eigen::Vector2d end_px = Eigen::Vector2d::Zero();
  /// The infinite 2D line l = (a, b, c), a^2 + b^2 = 1: l . (u, v, 1) is the signed distance (px).
  Eigen::Vector3d coeffs = Eigen::Vector3d::UnitZ();
  int octave = 0;
  double scale = 1.0;
  bool has_3d = false;  ///< endpoints back-projected with depth
  Eigen::Vector3d start_camera_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d end_camera_m = Eigen::Vector3d::Zero();
};

/// One plane seen in a frame, in the camera frame: n . x + d = 0.
struct PlaneObs {
  Eigen::Vector3d normal_camera = Eigen::Vector3d::UnitZ();
  double offset_m = 0.0;
  /// Information of the minimal residual [B^T (n_predicted - n); d_predicted - d] with
  /// B = an orthonormal tangent basis of n (3 x 3; units 1/rad^2 and 1/m^2).
  Eigen::Matrix3d information = Eigen::Matrix3d::Identity();
  Eigen::Vector3d centroid_camera_m = Eigen::Vector3d::Zero();
  int inliers = 0;  ///< supporting pixels
};

/// Everything extracted from one frame that the map keeps with a keyframe.
struct FrameFeatures {
  std::vector<KeyPointObs> points;
  std::vector<Descriptor> point_descriptors;  ///< one per point
  std::vector<LineObs> lines;
  std::vector<Descriptor> line_descriptors;  ///< one per line
  std::vector<PlaneObs> planes;
  /// Rotation of the Manhattan frame seen in the frame, when one was seen.
  std::optional<Eigen::Matrix3d> R_camera_manhattan;
};

struct KeyFrame {
  Id id = kNoId;
  api::Time t;
  Eigen::Isometry3d T_world_camera = Eigen::Isometry3d::Identity();
  std::shared_ptr<const FrameFeatures> features;
  /// Landmark of each feature (kNoId: none), index-aligned with features->points / lines / planes.
  std::vector<Id> point_ids, line_ids, plane_ids;
  /// Covisible keyframes and the number of map points shared with them.
  std::map<Id, int> covisibility;
  bool fixed = false;  ///< never moved by bundle adjustment (the first keyframe)
  int seq = -1;        ///< 0, 1, 2, ... in insertion order (set by the map)
};

struct MapPoint {
  Id id = kNoId;
  Eigen::Vector3d position_world_m = Eigen::Vector3d::Zero();
  Descriptor descriptor{};
  std::map<Id, int> observations;  ///< keyframe -> keypoint index
  Eigen::Vector3d normal_world = Eigen::Vector3d::UnitZ();  ///< mean viewing direction (unit)
  double min_distance_m = 0.0, max_distance_m = 1e9;        ///< scale-invariance range
  int visible = 1;  ///< frames in whose view it was predicted
  int found = 1;    ///< frames in which it was matched and an inlier
  Id first_keyframe = kNoId;
  Id reference_keyframe = kNoId;
  int created_seq = -1;  ///< sequence number of the keyframe that first saw it (set by the map)
  double found_ratio() const { return static_cast<double>(found) / static_cast<double>(visible); }
};

struct MapLine {
  Id id = kNoId;
  Eigen::Vector3d start_world_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d end_world_m = Eigen::Vector3d::Zero();
  Descriptor descriptor{};
  std::map<Id, int> observations;
  int visible = 1, found = 1;
  Id first_keyframe = kNoId;
  int created_seq = -1;  ///< sequence number of the keyframe that first saw it (set by the map)
  double found_ratio() const { return static_cast<double>(found) / static_cast<double>(visible); }
};

struct MapPlane {
  Id id = kNoId;
  Eigen::Vector3d normal_world = Eigen::Vector3d::UnitZ();
  double offset_m = 0.0;
  std::map<Id, int> observations;
  int visible = 1, found = 1;
  Id first_keyframe = kNoId;
};

/// The image pyramid the point features come from (for the points' scale-invariance range).
struct PyramidInfo {
  double scale_factor = 1.2;  ///< between octaves
  int levels = 8;
};

struct CullingOptions {
  /// A point or line found in fewer than this share of the frames that should have seen it is
  /// culled (ORB-SLAM2: 0.25). (default: 0.25)
  double min_found_ratio = 0.25;
  /// Keyframes after its first one by which a landmark must have this many observations.
  /// (default: 2 keyframes, 2 observations)
  int grace_keyframes = 2;
  int min_observations = 2;
  /// A keyframe is redundant when this share of its landmarks is seen by at least
  /// `redundant_observers` other keyframes at the same or a finer scale. (default: 0.9, 3)
  double redundant_ratio = 0.9;
  int redundant_observers = 3;
  /// Points farther than this (m) do not count for redundancy (ORB-SLAM2's close points).
  /// (default: 4.0)
  double redundant_max_depth_m = 4.0;
  /// Keyframes with fewer landmarks than this are never culled as redundant: in sparse scenes
  /// they carry the few lines and planes there are. (default: 40)
  int redundant_min_landmarks = 40;
};

/// The map's content. Not thread-safe: reach it through Map::read / Map::write.
class MapData {
 public:
  explicit MapData(PyramidInfo pyramid = {}) : pyramid_(pyramid) {}

  /// Adds a keyframe (its id is assigned here and returned). Landmark ids in point_ids etc. must
  /// exist; their observations are registered.
  Id add_keyframe(KeyFrame keyframe);
  /// Adds a landmark with no observations; returns its id.
  Id add_point(MapPoint point);
  Id add_line(MapLine line);
  Id add_plane(MapPlane plane);

  /// Records that feature `index` of keyframe `kf` sees the landmark (both sides).
  void add_point_observation(Id kf, Id point, int index);
  void add_line_observation(Id kf, Id line, int index);
  void add_plane_observation(Id kf, Id plane, int index);
  /// Removes one observation (both sides); a landmark left without observations is erased.
  void erase_point_observation(Id kf, Id point);
  void erase_line_observation(Id kf, Id line);
  void erase_plane_observation(Id kf, Id plane);
  /// Merges landmark `from` into `into`: its observations move (where the keyframe does not
  /// already see `into`) and `from` is erased.
  void replace_point(Id from, Id into);

  /// Recomputes a point's representative descriptor, mean viewing direction and distance range.
  void update_point(Id point);
  /// Recomputes the covisibility edges of `kf` (shared landmarks; an edge needs >= `min_shared`,
  /// or the best one is kept) on both sides.
  void update_covisibility(Id kf, int min_shared = 15);
  /// Up to `n` covisible keyframes of `kf`, most shared first.
  std::vector<Id> best_covisible(Id kf, std::size_t n) const;

  /// Culls points and lines of the recent keyframes that fail the found-ratio or observation
  /// rules (landmarks first seen at keyframe >= `current_kf` - 2 * grace are considered). Returns
  /// how many landmarks were erased.
  int cull_landmarks(Id current_kf, const CullingOptions& options);
  /// Culls the covisible keyframes of `current_kf` that are redundant (the 90% rule). Never the
  /// first keyframe nor `current_kf`. Returns the erased ids.
  std::vector<Id> cull_keyframes(Id current_kf, const CullingOptions& options);
  /// Erases a keyframe with its observations; covisibility of its neighbours is updated.
  void erase_keyframe(Id kf);

  const std::map<Id, KeyFrame>& keyframes() const { return keyframes_; }
  const std::unordered_map<Id, MapPoint>& points() const { return points_; }
  const std::unordered_map<Id, MapLine>& lines() const { return lines_; }
  const std::unordered_map<Id, MapPlane>& planes() const { return planes_; }
  KeyFrame* keyframe(Id id);
  MapPoint* point(Id id);
  MapLine* line(Id id);
  MapPlane* plane(Id id);
  const KeyFrame* keyframe(Id id) const;
  const MapPoint* point(Id id) const;
  const MapLine* line(Id id) const;
  const MapPlane* plane(Id id) const;
  const PyramidInfo& pyramid() const { return pyramid_; }
  /// Id of the newest keyframe (kNoId when empty).
  Id last_keyframe_id() const { return keyframes_.empty() ? kNoId : keyframes_.rbegin()->first; }

 private:
  PyramidInfo pyramid_;
  int next_seq_ = 0;
  Id next_id_ = 0;  // one id space for every kind, so ids never repeat across kinds
  std::map<Id, KeyFrame> keyframes_;
  std::unordered_map<Id, MapPoint> points_;
  std::unordered_map<Id, MapLine> lines_;
  std::unordered_map<Id, MapPlane> planes_;
};

/// A MapData behind a mutex, shared by tracking and local mapping.
class Map {
 public:
  explicit Map(PyramidInfo pyramid = {}) : data_(pyramid) {}
  Map(const Map&) = delete;
  Map& operator=(const Map&) = delete;

  /// Calls f(const MapData&) with the lock held; returns what f returns.
  template <typename F>
  decltype(auto) read(F&& f) const {
    std::lock_guard<std::mutex> lock(mutex_);
    return f(static_cast<const MapData&>(data_));
  }
  /// Calls f(MapData&) with the lock held; returns what f returns.
  template <typename F>
  decltype(auto) write(F&& f) {
    std::lock_guard<std::mutex> lock(mutex_);
    return f(data_);
  }

 private:
  mutable std::mutex mutex_;
  MapData data_;
};

}  // namespace slam::map
