#pragma once
// server::daemon::SlamRunner: the daemon's SLAM thread. Sensor callbacks (simulator thread, CAN
// receive thread, replay thread) hand samples over without blocking; the runner's own thread
// puts them in time order (a short reorder window, since the streams come from different
// threads) and pushes them into the slam::System. A tracker slower than the camera loses the
// oldest pending frames, counted, never the IMU or wheel samples.
//
// Epochs: each pipeline instance has a number (0 for the first, one more per reset()), and
// every estimate goes out with the number of the instance that made it, whichever thread it
// comes from (the runner's, or a pipeline's own: loop corrections). reset() returns the number
// of the instance it asks for, so that a consumer can drop what an older one still emits.

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
#include <variant>

#include "api/calibration.hpp"
#include "api/samples.hpp"
#include "slam/system.hpp"

namespace server::daemon {

/// Builds the pipeline: slam::create_system, or a test's stand-in (server/daemon/testing).
using SystemFactory = std::function<std::unique_ptr<slam::System>(const slam::SystemOptions&, const api::Calibration&,
                                                                  slam::EstimateCallback)>;

struct SlamRunnerOptions {
  slam::SystemOptions system;
  /// Empty: slam::create_system. (default: empty)
  SystemFactory factory;
  /// Frames waiting for the tracker at most; older ones are dropped. (default: 2)
  std::size_t max_pending_frames = 2;
  /// IMU + wheel samples waiting at most (a stalled engine must not grow memory). (default: 20000)
  std::size_t max_pending_samples = 20000;
  /// A sample is processed once a sample this much newer has arrived, or once it has waited
  /// twice this long (s), so that streams from different threads reach the engine in stamp
  /// order. (default: 0.03)
  double reorder_window_s = 0.03;
};

/// An estimate and the epoch of the pipeline instance that made it (see the file comment).
using EpochEstimateCallback = std::function<void(const slam::Estimate&, std::uint64_t epoch)>;

struct SlamRunnerCounters {
  std::uint64_t samples_in = 0;        ///< samples handed over
  std::uint64_t frames_dropped = 0;    ///< frames dropped because the tracker was behind
  std::uint64_t samples_dropped = 0;   ///< IMU/wheel samples dropped (queue full)
  std::uint64_t late_samples = 0;      ///< arrived older than one already processed: dropped
  std::uint64_t estimates = 0;         ///< estimates out
  std::uint64_t resets = 0;
  std::uint64_t map_load_failures = 0;  ///< restarts that could not load the map (ran without)
};

class SlamRunner {
 public:
  using Sample = std::variant<api::ImageFrame, api::ImuSample, api::WheelSample>;

  /// Builds the pipeline, epoch 0 (throws std::invalid_argument for an unknown one, as
  /// create_system). `on_estimate` runs on the runner's thread, or on a pipeline's own thread
  /// (loop corrections), never under the runner's lock.
  SlamRunner(SlamRunnerOptions options, api::Calibration calibration, EpochEstimateCallback on_estimate);
  ~SlamRunner();  ///< stop()
  SlamRunner(const SlamRunner&) = delete;
  SlamRunner& operator=(const SlamRunner&) = delete;

  void start();
  /// Processes nothing more; finishes the pipeline and joins the thread. Idempotent.
  void stop();

  /// Any thread; never blocks on the engine.
  void push(Sample sample);
  /// Rebuilds the pipeline on the runner's thread. The samples pending now are discarded, the
  /// ones pushed after the call go to the new pipeline. With a calibration (a live camera's
  /// CameraInfo), the new pipeline uses it. Returns the new pipeline's epoch: estimates with
  /// another one come from an older pipeline (still finishing). Takes the runner's lock only
  /// (a caller may hold its own).
  std::uint64_t reset(std::optional<api::Calibration> calibration = std::nullopt);

  SlamRunnerCounters counters() const;
  /// The current pipeline's counters (System::counters(): loop closure's, map saves').
  std::map<std::string, double> pipeline_counters() const;
  /// Writes the current pipeline's map (System::save_map) to `path`, any time: while running, a
  /// consistent snapshot the pipeline takes without holding up its tracking; during a reset, the
  /// old pipeline's; after stop(), the last one's. Throws std::runtime_error (no map in this
  /// pipeline, cannot write).
  void save_map(const std::string& path) const;
  std::string pipeline() const { return options_.system.pipeline; }

 private:
  struct Pending {
    Sample sample;
    std::chrono::steady_clock::time_point arrived;
  };
  void loop();
  std::shared_ptr<slam::System> make_system(const slam::SystemOptions& options, std::uint64_t epoch);
  std::shared_ptr<slam::System> current_system() const;

  const SlamRunnerOptions options_;
  api::Calibration calibration_;  // the runner's thread's (a reset's new one is handed over under mutex_)
  std::optional<api::Calibration> next_calibration_;  // under mutex_
  const EpochEstimateCallback on_estimate_;
  // Used by the runner's thread without the lock (it is the only one to replace it, under
  // mutex_); other threads take a reference under mutex_ (save_map), which keeps a replaced
  // pipeline alive until they are done.
  std::shared_ptr<slam::System> system_;

  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::multimap<std::int64_t, Pending> pending_;  // by stamp (ns)
  std::size_t pending_frames_ = 0;
  std::int64_t newest_ns_ = INT64_MIN;     // newest stamp handed over
  std::int64_t processed_ns_ = INT64_MIN;  // stamp of the last sample pushed into the engine
  bool reset_requested_ = false;
  std::uint64_t epoch_ = 0;  // of the pipeline the latest reset() asked for (under mutex_)
  bool stop_ = false;
  SlamRunnerCounters counters_;
  bool map_unloadable_ = false;  // a restart could not load system.load_map: later ones go without
  std::thread thread_;
};

}  // namespace server::daemon
