#pragma once
// The odometry baseline behind slam::System: one Estimate per wheel sample.

#include <memory>

#include "slam/core/system.hpp"
#include "slam/odometry/wheel_odometry.hpp"

namespace slam::internal {

std::unique_ptr<System> create_odometry_system(const odometry::WheelOdometryOptions& options,
                                               const Eigen::Isometry3d& T_body_camera,
                                               EstimateCallback on_estimate);

}  // namespace slam::internal
