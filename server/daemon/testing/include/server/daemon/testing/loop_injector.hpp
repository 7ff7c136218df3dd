#pragma once
/// @file
/// server::daemon::testing::LoopInjector: puts loop-closure corrections into the daemon's real
/// SLAM path on demand, for tests of what the daemon, the API and the dashboard do with them
/// (a real loop needs a visual pipeline and a long looped run: too slow for CI). Its seams()
/// build the configured pipeline (slam::create_system) behind a wrapper that, once inject()
/// was called, folds the given correction into every estimate (T_world_body, T_world_camera,
/// T_world_odom) and sets Estimate::loop on the first one, as a pipeline with loop closure does.

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "server/daemon/daemon.hpp"
#include "slam/system.hpp"

namespace server::daemon::testing {

class LoopInjector {
 public:
  /// For Daemon's constructor. The injector must outlive the daemon.
  DaemonSeams seams() {
    DaemonSeams s;
    s.make_system = [this](const slam::SystemOptions& o, const api::Calibration& c, slam::EstimateCallback cb) {
      return std::unique_ptr<slam::System>(new Wrapper(*this, o, c, std::move(cb)));
    };
    return s;
  }

  /// The next estimate carries `correction` (as Estimate::loop) and it, and every one after,
  /// has correction.T_world_odom folded in.
  void inject(slam::LoopCorrection correction) {
    std::lock_guard<std::mutex> lock(mutex_);
    pending_ = std::make_shared<const slam::LoopCorrection>(std::move(correction));
  }
  /// Corrections that went out with an estimate so far.
  int delivered() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return delivered_;
  }
  /// The pipeline's own pose (without an injected correction) of the first estimate that
  /// tracked: the one the daemon anchors its world frame with. Identity before.
  Eigen::Isometry3d first_pose() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return first_pose_;
  }
  /// Stamps of the estimates delivered so far (the daemon's clock), oldest first.
  std::vector<api::Time> stamps() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return stamps_;
  }

 private:
  class Wrapper : public slam::System {
   public:
    Wrapper(LoopInjector& owner, const slam::SystemOptions& o, const api::Calibration& c, slam::EstimateCallback cb)
        : owner_(owner), out_(std::move(cb)) {
      inner_ = slam::create_system(o, c, [this](const slam::Estimate& e) { forward(e); });
    }
    void push(const api::ImageFrame& f) override { inner_->push(f); }
    void push(const api::ImuSample& s) override { inner_->push(s); }
    void push(const api::WheelSample& s) override { inner_->push(s); }
    void finish() override { inner_->finish(); }
    void save_map(const std::string& path) const override { inner_->save_map(path); }
    std::vector<slam::SlipEvent> slip_events() const override { return inner_->slip_events(); }
    std::map<std::string, double> counters() const override { return inner_->counters(); }
    std::string name() const override { return inner_->name(); }

   private:
    void forward(const slam::Estimate& in) {
      slam::Estimate e = in;
      {
        std::lock_guard<std::mutex> lock(owner_.mutex_);
        if (owner_.pending_) {
          e.loop = std::move(owner_.pending_);
          owner_.pending_.reset();
          C_ = e.loop->T_world_odom;
          ++owner_.delivered_;
        }
        owner_.stamps_.push_back(e.t);
        const bool posed = e.state == slam::TrackingState::kTracking || e.state == slam::TrackingState::kLost;
        if (posed && !owner_.posed_) {
          owner_.posed_ = true;
          owner_.first_pose_ = in.T_world_body;
        }
      }
      e.T_world_body = C_ * in.T_world_body;
      e.T_world_camera = C_ * in.T_world_camera;
      e.T_world_odom = C_;
      out_(e);
    }
    LoopInjector& owner_;
    slam::EstimateCallback out_;
    std::unique_ptr<slam::System> inner_;
    Eigen::Isometry3d C_ = Eigen::Isometry3d::Identity();  // the estimates' thread only
  };

  mutable std::mutex mutex_;
  std::shared_ptr<const slam::LoopCorrection> pending_;
  int delivered_ = 0;
  bool posed_ = false;
  Eigen::Isometry3d first_pose_ = Eigen::Isometry3d::Identity();
  std::vector<api::Time> stamps_;
};

}  // namespace server::daemon::testing
