#pragma once
/// @file
/// server::daemon::testing::ScriptedPipelines: stand-in SLAM pipelines whose estimates a test
/// emits by hand, from any thread, for what the daemon does with them (anchoring across a
/// reset, late estimates of an old pipeline, map saves). Its seams() build one pipeline per
/// (re)start of the daemon's SLAM thread, numbered 0, 1, ...; samples pushed into them are
/// ignored. A test can hold a pipeline inside finish() (as a real one drains its threads) and
/// emit from it meanwhile, as its loop-closure thread would.

#include <Eigen/Geometry>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "server/daemon/daemon.hpp"
#include "slam/system.hpp"

namespace server::daemon::testing {

class ScriptedPipelines {
 public:
  ScriptedPipelines() = default;
  ScriptedPipelines(const ScriptedPipelines&) = delete;
  ScriptedPipelines& operator=(const ScriptedPipelines&) = delete;
  ~ScriptedPipelines() {
    std::lock_guard<std::mutex> lock(mutex_);
    held_.clear();  // nothing stays held once the test is over
    changed_.notify_all();
  }

  /// For Daemon's constructor. Must outlive the daemon.
  DaemonSeams seams() {
    DaemonSeams s;
    s.make_system = [this](const slam::SystemOptions&, const api::Calibration&, slam::EstimateCallback cb) {
      std::lock_guard<std::mutex> lock(mutex_);
      const std::size_t index = callbacks_.size();
      callbacks_.push_back(std::move(cb));
      changed_.notify_all();
      return std::unique_ptr<slam::System>(new Pipeline(*this, index));
    };
    return s;
  }

  /// Waits until pipeline `index` was built (false after `timeout`: a bound, not a timing test).
  bool wait_built(std::size_t index, std::chrono::seconds timeout = std::chrono::seconds(20)) {
    std::unique_lock<std::mutex> lock(mutex_);
    return changed_.wait_for(lock, timeout, [&] { return callbacks_.size() > index; });
  }
  /// Pipeline `index` emits a tracking estimate at `T_world_body` (its own frame), stamp `t`, on
  /// the caller's thread. Works also while it finishes, or after (a callback outlives it).
  void emit(std::size_t index, api::Time t, const Eigen::Isometry3d& T_world_body) {
    slam::EstimateCallback cb;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (index >= callbacks_.size()) throw std::logic_error("ScriptedPipelines: no pipeline " + std::to_string(index));
      cb = callbacks_[index];
    }
    slam::Estimate e;
    e.t = t;
    e.state = slam::TrackingState::kTracking;
    e.T_world_body = T_world_body;
    e.T_world_camera = T_world_body;
    cb(e);
  }
  /// Pipeline `index`'s finish() waits until release_finish(index).
  void hold_finish(std::size_t index) {
    std::lock_guard<std::mutex> lock(mutex_);
    held_[index] = true;
  }
  void release_finish(std::size_t index) {
    std::lock_guard<std::mutex> lock(mutex_);
    held_.erase(index);
    changed_.notify_all();
  }
  /// Waits until pipeline `index` entered finish().
  bool wait_finishing(std::size_t index, std::chrono::seconds timeout = std::chrono::seconds(20)) {
    std::unique_lock<std::mutex> lock(mutex_);
    return changed_.wait_for(lock, timeout, [&] { return finishing_.count(index) > 0; });
  }

  /// What every pipeline's counters() reports (none by default: a pipeline without loop closure).
  void set_counters(std::map<std::string, double> counters) {
    std::lock_guard<std::mutex> lock(mutex_);
    counters_ = std::move(counters);
  }
  /// save_map() throws std::runtime_error(`what`) from now on; empty: it writes `contents`.
  void set_save_error(std::string what) {
    std::lock_guard<std::mutex> lock(mutex_);
    save_error_ = std::move(what);
  }
  /// The paths save_map() was called with, in order.
  std::vector<std::string> saved_paths() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return saved_;
  }
  static constexpr const char* contents = "scripted map\n";

 private:
  class Pipeline : public slam::System {
   public:
    Pipeline(ScriptedPipelines& owner, std::size_t index) : owner_(owner), index_(index) {}
    void push(const api::ImageFrame&) override {}
    void push(const api::ImuSample&) override {}
    void push(const api::WheelSample&) override {}
    void finish() override {
      std::unique_lock<std::mutex> lock(owner_.mutex_);
      owner_.finishing_[index_] = true;
      owner_.changed_.notify_all();
      owner_.changed_.wait(lock, [&] { return owner_.held_.count(index_) == 0; });
    }
    std::map<std::string, double> counters() const override {
      std::lock_guard<std::mutex> lock(owner_.mutex_);
      return owner_.counters_;
    }
    void save_map(const std::string& path) const override {
      std::lock_guard<std::mutex> lock(owner_.mutex_);
      owner_.saved_.push_back(path);
      if (!owner_.save_error_.empty()) throw std::runtime_error(owner_.save_error_);
      std::ofstream(path, std::ios::binary | std::ios::trunc) << contents;
    }
    std::string name() const override { return "scripted"; }

   private:
    ScriptedPipelines& owner_;
    const std::size_t index_;
  };

  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::vector<slam::EstimateCallback> callbacks_;  // by pipeline index
  std::map<std::size_t, bool> held_, finishing_;
  std::map<std::string, double> counters_;
  std::string save_error_;
  std::vector<std::string> saved_;
};

}  // namespace server::daemon::testing
