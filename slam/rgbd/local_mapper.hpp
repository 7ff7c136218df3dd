#pragma once
// OMFF-SLAM's local mapping (internal to slam_rgbd): for each new keyframe, culling of recent
// landmarks, local bundle adjustment over the covisible keyframes and their points, lines and
// planes (outer keyframes fixed), and culling of redundant keyframes. Runs on its own thread, or
// in step with the caller when synchronous.

#include <Eigen/Core>
#include <atomic>
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include "residuals.hpp"
#include "slam/map/map.hpp"
#include "slam/rgbd/omff_system.hpp"

namespace slam::rgbd::internal {

class LocalMapper {
 public:
  LocalMapper(const OmffOptions& options, std::shared_ptr<map::Map> map, const Pinhole& K);
  ~LocalMapper();
  LocalMapper(const LocalMapper&) = delete;
  LocalMapper& operator=(const LocalMapper&) = delete;

  /// Hands over a keyframe already in the map. Synchronous: processed before returning.
  void insert(map::Id keyframe);
  /// Nothing queued and nothing being processed.
  bool idle() const;
  std::size_t queued() const;
  /// The map's Manhattan frame in world, once tracking has fixed it.
  void set_world_manhattan(const Eigen::Matrix3d& R_world_manhattan);
  /// Processes what is queued and joins the thread.
  void finish();

  /// One keyframe's work (public for tests): culling, local BA, keyframe culling.
  void process(map::Id keyframe);
  /// Local bundle adjustment around `keyframe`; returns the number of outlier observations
  /// removed.
  int local_bundle_adjustment(map::Id keyframe);
  /// New map points for the keypoints of `keyframe` without one, triangulated with its
  /// neighbours (triangulation.hpp); returns how many were created.
  int triangulate_new_points(map::Id keyframe);
  /// Map points created by triangulation so far.
  long triangulated() const { return triangulated_.load(); }

 private:
  void run();

  OmffOptions options_;
  std::shared_ptr<map::Map> map_;
  Pinhole K_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<map::Id> queue_;
  bool busy_ = false;
  bool stop_ = false;
  std::optional<Eigen::Matrix3d> R_world_manhattan_;  // under mutex_
  std::atomic<long> triangulated_{0};
  std::thread thread_;
};

}  // namespace slam::rgbd::internal
