#include "slam/system.hpp"

#include <stdexcept>

#include "odometry_system.hpp"
#include "slam/rgbd/omff_system.hpp"
#include "slam/vio/ims_system.hpp"

namespace slam {

std::unique_ptr<System> create_system(const SystemOptions& options, const api::Calibration& calibration,
                                      EstimateCallback on_estimate) {
  if (options.pipeline == "odometry" || options.pipeline == "wheels") {
    if (!options.load_map.empty()) throw std::invalid_argument("the " + options.pipeline + " pipeline cannot load a map");
    auto o = odometry::WheelOdometryOptions::from_calibration(calibration);
    o.use_gyro = options.pipeline == "odometry";
    o.keep_trajectory = false;  // the estimates carry every pose
    return internal::create_odometry_system(o, calibration.T_body_camera, std::move(on_estimate));
  }
  if (options.pipeline == "ims") {
    vio::ImsOptions o;
    o.encoder_weight = options.encoder_weight;
    if (!options.level_start) o.level_start_sigma_rad = 0.0;
    o.synchronous = options.synchronous;
    o.loop_closure = options.loop;
    o.geometric_loops = options.geometric_loops;
    o.floor_loops = options.floor_loops;
    o.load_map = options.load_map;
    return vio::create_ims_system(o, calibration, std::move(on_estimate));
  }
  if (options.pipeline == "omff") {
    rgbd::OmffOptions o = rgbd::OmffOptions::from_feature_set(options.features);
    o.synchronous = options.synchronous;
    o.use_wheel_prior = options.wheel_prior;
    o.loop_closure = options.loop;
    o.geometric_loops = options.geometric_loops;
    o.floor_loops = options.floor_loops;
    o.load_map = options.load_map;
    return rgbd::create_omff_system(o, calibration, std::move(on_estimate));
  }
  throw std::invalid_argument("unknown pipeline '" + options.pipeline + "' (odometry, wheels, ims, omff)");
}

}  // namespace slam
