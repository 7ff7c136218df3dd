#pragma once
// A covered lens in a test (slam_run --cover does the same): black colour, no valid depth, the
// IMU and wheels still counting; and the truth to judge the pipeline by.

#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "api/samples.hpp"
#include "slam/geometry/stamped_pose.hpp"

namespace slam::test {

/// Blacks out a frame: colour all zero, depth all zero (no valid depth).
inline void cover_frame(api::ImageFrame& f) {
  f.color.data = std::make_shared<std::vector<std::uint8_t>>(f.color.data->size(), 0);
  if (f.depth.data) f.depth.data = std::make_shared<std::vector<std::uint8_t>>(f.depth.data->size(), 0);
}

/// The ground-truth pose nearest to t (the simulator writes it at 100 Hz).
inline Eigen::Isometry3d truth_at(const std::vector<api::StampedPose>& truth, api::Time t) {
  const api::StampedPose* best = &truth.front();
  for (const auto& p : truth) {
    if (std::abs(api::seconds_between(p.t, t)) < std::abs(api::seconds_between(best->t, t))) best = &p;
  }
  return geometry::to_isometry(*best);
}

/// The camera's motion between two estimates (from before a cover to after it): the true one and
/// the estimate's error against it (truth^-1 * estimated; a wrong anchor shows as metres).
struct CoverMotion {
  Eigen::Isometry3d truth;
  Eigen::Isometry3d error;
};
template <typename Estimate>
CoverMotion motion_across(const std::vector<api::StampedPose>& truth, const Estimate& from, const Estimate& to) {
  const Eigen::Isometry3d est = from.T_world_camera.inverse() * to.T_world_camera;
  const Eigen::Isometry3d gt = truth_at(truth, from.t).inverse() * truth_at(truth, to.t);
  return {gt, gt.inverse() * est};
}

}  // namespace slam::test
