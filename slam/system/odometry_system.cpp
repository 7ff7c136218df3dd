#include "odometry_system.hpp"

#include <Eigen/Geometry>
#include <chrono>
#include <optional>

#include "slam/geometry/stamped_pose.hpp"

namespace slam::internal {
namespace {

class OdometrySystem final : public System {
 public:
  OdometrySystem(const odometry::WheelOdometryOptions& options, const Eigen::Isometry3d& T_body_camera,
                 EstimateCallback on_estimate)
      : odometry_(options),
        use_gyro_(options.use_gyro),
        T_body_camera_(T_body_camera),
        on_estimate_(std::move(on_estimate)) {}

  void push(const api::ImageFrame&) override {}  // the odometry does not look at the camera
  void push(const api::ImuSample& imu) override { odometry_.push(imu); }
  void push(const api::WheelSample& wheels) override {
    const auto t0 = std::chrono::steady_clock::now();
    const api::StampedPose& pose = odometry_.push(wheels);
    Estimate e;
    e.t = pose.t;
    e.state = TrackingState::kTracking;
    e.T_world_body = geometry::to_isometry(pose);
    e.T_world_camera = e.T_world_body * T_body_camera_;
    if (last_) {
      const double dt = api::seconds_between(pose.t, last_->t);
      if (dt > 0.0) e.v_world_body_mps = (pose.p - last_->p) / dt;
    }
    last_ = pose;
    e.frame_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (on_estimate_) on_estimate_(e);
  }
  void finish() override {}
  std::string name() const override { return use_gyro_ ? "odometry" : "wheels"; }

 private:
  odometry::WheelOdometry odometry_;
  bool use_gyro_;
  Eigen::Isometry3d T_body_camera_;
  EstimateCallback on_estimate_;
  std::optional<api::StampedPose> last_;
};

}  // namespace

std::unique_ptr<System> create_odometry_system(const odometry::WheelOdometryOptions& options,
                                               const Eigen::Isometry3d& T_body_camera,
                                               EstimateCallback on_estimate) {
  return std::make_unique<OdometrySystem>(options, T_body_camera, std::move(on_estimate));
}

}  // namespace slam::internal
