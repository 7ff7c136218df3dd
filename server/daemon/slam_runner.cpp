#include "slam_runner.hpp"

#include <chrono>
#include <stdexcept>

namespace server::daemon {

namespace {

std::int64_t stamp_ns(const SlamRunner::Sample& s) {
  return std::visit([](const auto& x) { return x.t.ns(); }, s);
}

}  // namespace

SlamRunner::SlamRunner(SlamRunnerOptions options, api::Calibration calibration, EpochEstimateCallback on_estimate)
    : options_(std::move(options)), calibration_(std::move(calibration)), on_estimate_(std::move(on_estimate)) {
  system_ = make_system(options_.system, 0);  // throws for a bad map file: the daemon's start fails
}

SlamRunner::~SlamRunner() { stop(); }

std::shared_ptr<slam::System> SlamRunner::make_system(const slam::SystemOptions& options, std::uint64_t epoch) {
  // The pipeline's estimates, from whichever of its threads, carry the epoch it was built for.
  auto on_estimate = [this, epoch](const slam::Estimate& e) {
    {
      std::lock_guard lock(mutex_);
      ++counters_.estimates;
    }
    if (on_estimate_) on_estimate_(e, epoch);
  };
  if (options_.factory) return options_.factory(options, calibration_, std::move(on_estimate));
  return slam::create_system(options, calibration_, std::move(on_estimate));
}

std::shared_ptr<slam::System> SlamRunner::current_system() const {
  std::lock_guard lock(mutex_);
  return system_;
}

void SlamRunner::save_map(const std::string& path) const { current_system()->save_map(path); }

std::map<std::string, double> SlamRunner::pipeline_counters() const { return current_system()->counters(); }

void SlamRunner::start() {
  if (thread_.joinable()) return;
  thread_ = std::thread([this] { loop(); });
}

void SlamRunner::stop() {
  {
    std::lock_guard lock(mutex_);
    if (stop_) return;
    stop_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
  if (system_) system_->finish();
}

void SlamRunner::push(Sample sample) {
  const std::int64_t t = stamp_ns(sample);
  const bool frame = std::holds_alternative<api::ImageFrame>(sample);
  {
    std::lock_guard lock(mutex_);
    if (stop_) return;
    ++counters_.samples_in;
    if (t <= processed_ns_) {  // too late: the engine has moved past it
      ++counters_.late_samples;
      return;
    }
    if (frame && pending_frames_ >= options_.max_pending_frames) {
      for (auto it = pending_.begin(); it != pending_.end(); ++it) {
        if (std::holds_alternative<api::ImageFrame>(it->second.sample)) {
          pending_.erase(it);
          --pending_frames_;
          ++counters_.frames_dropped;
          break;
        }
      }
    }
    if (!frame && pending_.size() - pending_frames_ >= options_.max_pending_samples) {
      ++counters_.samples_dropped;
      return;
    }
    if (frame) ++pending_frames_;
    newest_ns_ = std::max(newest_ns_, t);
    pending_.emplace(t, Pending{std::move(sample), std::chrono::steady_clock::now()});
  }
  wake_.notify_one();
}

std::uint64_t SlamRunner::reset(std::optional<api::Calibration> calibration) {
  std::uint64_t epoch = 0;
  {
    std::lock_guard lock(mutex_);
    reset_requested_ = true;
    epoch = ++epoch_;
    if (calibration) next_calibration_ = std::move(calibration);
    // Discarded now, so that what is pushed after this call reaches the new pipeline.
    pending_.clear();
    pending_frames_ = 0;
    processed_ns_ = INT64_MIN;
    newest_ns_ = INT64_MIN;
  }
  wake_.notify_one();
  return epoch;
}

SlamRunnerCounters SlamRunner::counters() const {
  std::lock_guard lock(mutex_);
  return counters_;
}

void SlamRunner::loop() {
  const auto window_ns = static_cast<std::int64_t>(options_.reorder_window_s * 1e9);
  const auto max_wait = std::chrono::nanoseconds(2 * window_ns);
  std::unique_lock lock(mutex_);
  while (!stop_) {
    if (reset_requested_) {
      reset_requested_ = false;
      ++counters_.resets;
      if (next_calibration_) {
        calibration_ = std::move(*next_calibration_);
        next_calibration_.reset();
      }
      // The latest reset's number: resets that came meanwhile are served by this one build.
      const std::uint64_t epoch = epoch_;
      lock.unlock();
      system_->finish();
      // The map loaded at start may be gone or changed since: the new pipeline then runs
      // without it (counted) rather than the thread dying.
      slam::SystemOptions so = options_.system;
      if (map_unloadable_) so.load_map.clear();
      std::shared_ptr<slam::System> next;
      bool map_failed = false;
      try {
        next = make_system(so, epoch);
      } catch (const std::runtime_error&) {
        if (so.load_map.empty()) throw;
        map_unloadable_ = true;
        map_failed = true;
        so.load_map.clear();
        next = make_system(so, epoch);
      }
      lock.lock();
      if (map_failed) ++counters_.map_load_failures;
      system_.swap(next);
      lock.unlock();
      next.reset();  // the old pipeline goes (not under the lock), unless a save_map() still uses it
      lock.lock();
      continue;
    }
    // The oldest pending sample, once it is safely in order.
    const auto now = std::chrono::steady_clock::now();
    if (!pending_.empty()) {
      auto it = pending_.begin();
      if (newest_ns_ - it->first >= window_ns || now - it->second.arrived >= max_wait) {
        Sample s = std::move(it->second.sample);
        if (std::holds_alternative<api::ImageFrame>(s)) --pending_frames_;
        processed_ns_ = it->first;
        pending_.erase(it);
        lock.unlock();
        std::visit([this](const auto& x) { system_->push(x); }, s);
        lock.lock();
        continue;
      }
      wake_.wait_until(lock, it->second.arrived + max_wait);
    } else {
      wake_.wait(lock);
    }
  }
}

}  // namespace server::daemon
