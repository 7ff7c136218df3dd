#include "slam/system.hpp"

#include <stdexcept>

#include "odometry_system.hpp"

namespace slam {

std::unique_ptr<System> create_system(const SystemOptions& options, const api::Calibration& calibration,
                                      EstimateCallback on_estimate) {
  if (options.pipeline == "odometry" || options.pipeline == "wheels") {
    auto o = odometry::WheelOdometryOptions::from_calibration(calibration);
    o.use_gyro = options.pipeline == "odometry";
    o.keep_trajectory = false;  // the estimates carry every pose
    return internal::create_odometry_system(o, calibration.T_body_camera, std::move(on_estimate));
  }
  // Pipelines register here as they land: "omff" (slam/rgbd), "ims" (slam/vio).
  throw std::invalid_argument("unknown pipeline '" + options.pipeline + "' (odometry, wheels)");
}

}  // namespace slam
