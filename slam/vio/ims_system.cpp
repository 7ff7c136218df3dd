#include "slam/vio/ims_system.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <iterator>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>
#include <utility>

#include "estimator.hpp"
#include "slam/klt/tracker.hpp"
#include "slam/loop/loop_closer.hpp"
#include "slam/odometry/encoder_twist.hpp"
#include "slam/odometry/slip_detector.hpp"
#include "slam/vio/preintegration.hpp"

namespace slam::vio {
namespace {

using internal::EncoderMeasurement;
using internal::Estimator;
using internal::EstimatorOptions;
using internal::FramePacket;
using internal::WindowState;

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

bool finite(const Eigen::Isometry3d& T) { return T.matrix().allFinite(); }

class ImsSystem final : public System {
 public:
  ImsSystem(const ImsOptions& options, const api::Calibration& calibration, EstimateCallback on_estimate)
      : options_(options),
        calibration_(calibration),
        on_estimate_(std::move(on_estimate)),
        tracker_(calibration.camera),
        detector_(odometry::SlipDetectorOptions::from_calibration(calibration)),
        twist_options_(odometry::EncoderTwistOptions::from_calibration(calibration)) {
    EstimatorOptions eo;
    eo.imu = ImuOptions::from_calibration(calibration.imu);
    eo.imu.interval_mean_readings = options.imu_interval_mean;
    T_imu_camera_ = calibration.T_body_imu.inverse() * calibration.T_body_camera;
    T_imu_body_ = calibration.T_body_imu.inverse();
    eo.T_imu_camera = T_imu_camera_;
    eo.focal_px = 0.5 * (calibration.camera.fx + calibration.camera.fy);
    eo.pixel_sigma_px = options.pixel_sigma_px;
    eo.window_keyframes = options.window_keyframes;
    eo.body_up_imu = T_imu_body_.linear() * Eigen::Vector3d::UnitZ();
    eo.encoder_sigma_mps = Eigen::Vector3d::Constant(options.encoder_sigma_mps);
    eo.encoder_increment_fraction = options.encoder_increment_fraction;
    eo.level_start_sigma_rad = options.level_start_sigma_rad;
    if (options.encoder_weight == "slip") eo.encoder_mode = 0;
    else if (options.encoder_weight == "fixed") eo.encoder_mode = 1;
    else if (options.encoder_weight == "off") eo.encoder_mode = 2;
    else throw std::invalid_argument("unknown encoder weight '" + options.encoder_weight + "' (slip, fixed, off)");
    // Without the wheels the long tracks carry the metric scale across the window: cut at each
    // marginalization, visual-inertial alone lost it (od_cuboid 158 cm against 93; docs/ims.md).
    eo.restart_marginalized_tracks = options.restart_marginalized_tracks && eo.encoder_mode != 2;
    if (options.window_keyframes < 2) throw std::invalid_argument("ims: window_keyframes must be >= 2");
    imu_options_ = eo.imu;
    estimator_ = std::make_unique<Estimator>(eo);
    if (options.loop_closure) {
      loop::LoopCloserOptions lo;
      lo.synchronous = options.synchronous;  // the world's z is already vertical (gravity)
      lo.geometric_loops = options.geometric_loops;
      lo.floor_loops = options.floor_loops;
      loop_ = std::make_unique<loop::LoopCloser>(loop::shared_default_vocabulary(), calibration, lo);
      if (!options.load_map.empty()) loop_->load_map(options.load_map);
    } else if (!options.load_map.empty()) {
      throw std::invalid_argument("ims: a map to load needs loop closure");
    }
    if (!options.synchronous) worker_ = std::thread([this] { run_window(); });
  }

  ~ImsSystem() override {
    stop_worker();
    if (loop_) loop_->finish();
  }

  void push(const api::ImageFrame& frame) override {
    if (finished_) return;
    pending_frames_.push_back(frame);
    // A frame waits until the IMU covers its stamp; a newer frame releases the older ones.
    while (pending_frames_.size() > 1) {
      const api::ImageFrame f = pending_frames_.front();
      pending_frames_.pop_front();
      process_frame(f);
    }
    release_covered_frames();
  }

  void push(const api::ImuSample& imu) override {
    if (finished_) return;
    if (!imu.gyro_radps.allFinite() || !imu.accel_mps2.allFinite()) {
      pending_issues_ |= kIssueBadTimestamp;
      return;
    }
    if (!imu_.empty()) {
      const double dt = api::seconds_between(imu.t, imu_.back().t);
      if (!(dt > 0.0)) {
        pending_issues_ |= kIssueBadTimestamp;  // out of order or duplicated: skipped
        return;
      }
      if (nominal_imu_dt_ > 0.0 && dt > std::max(3.0 * nominal_imu_dt_, 0.02)) pending_issues_ |= kIssueImuGap;
      // No IMU for this long: the window bridges it with one interval, which says nothing of
      // the motion (a kidnap, slam_run --gap): lost until relocalized without a prior.
      if (dt > kKidnapImuGapS) kidnapped_ = true;
      if (dt < 0.1) nominal_imu_dt_ = nominal_imu_dt_ > 0.0 ? 0.99 * nominal_imu_dt_ + 0.01 * dt : dt;
    }
    imu_.push_back(imu);
    detector_.push(imu);
    release_covered_frames();
  }

  void push(const api::WheelSample& wheels) override {
    if (finished_) return;
    if (last_wheels_) {
      const odometry::EncoderTwist tw = odometry::encoder_twist(*last_wheels_, wheels, twist_options_);
      if (odometry::usable(tw.status)) {
        twists_.push_back(tw);
        while (twists_.size() > 2000) twists_.pop_front();
      } else if (tw.status == odometry::EncoderStatus::kJump) {
        pending_issues_ |= kIssueEncoderJump;
      } else {
        pending_issues_ |= kIssueBadTimestamp;
        return;  // keep the last good sample
      }
    }
    last_wheels_ = wheels;
    have_wheels_ = true;
    detector_.push(wheels);
  }

  void finish() override {
    if (finished_) return;
    while (!pending_frames_.empty()) {
      const api::ImageFrame f = pending_frames_.front();
      pending_frames_.pop_front();
      process_frame(f);
    }
    detector_.finish();
    stop_worker();
    if (loop_) loop_->finish();
    finished_ = true;
  }

  std::map<std::string, double> counters() const override {
    std::map<std::string, double> out = loop_ ? loop::to_counters(loop_->stats()) : std::map<std::string, double>{};
    InitCounters init;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      init = init_counters_;
    }
    // How the window started (docs/ims.md "Initialization"): 0 not yet, 1 at rest, 2 moving
    // (visual gyro bias), 3 moving with the prior bias.
    out["ims_init_method"] = init.method;
    out["ims_init_attempts"] = init.attempts;
    out["ims_init_refused_slip"] = init.refused_slip;
    out["ims_init_pairs_rejected"] = init.pairs_rejected;
    out["ims_init_refused_bias"] = init.refused_bias;
    out["ims_init_refused_alignment"] = init.refused_alignment;
    return out;
  }

  void save_map(const std::string& path) const override {
    if (!loop_) System::save_map(path);
    loop_->save_map(path);
  }

  std::vector<SlipEvent> slip_events() const override {
    std::vector<SlipEvent> out = detector_.events();
    if (const auto open = detector_.open_event()) out.push_back(*open);
    return out;
  }

  std::string name() const override { return "ims"; }

 private:
  void release_covered_frames() {
    while (!pending_frames_.empty() && !imu_.empty() && imu_.back().t >= pending_frames_.front().t) {
      const api::ImageFrame f = pending_frames_.front();
      pending_frames_.pop_front();
      process_frame(f);
    }
  }

  // The reading valid at t: interval mean -> the reading whose interval holds t; instantaneous
  // -> linear interpolation. Holds the last reading past the end.
  api::ImuSample reading_at(api::Time t) const {
    api::ImuSample s;
    s.t = t;
    const auto it = std::lower_bound(imu_.begin(), imu_.end(), t, [](const api::ImuSample& a, api::Time b) { return a.t < b; });
    if (it == imu_.end()) {
      s.gyro_radps = imu_.back().gyro_radps;
      s.accel_mps2 = imu_.back().accel_mps2;
    } else if (it->t == t || it == imu_.begin() || imu_options_.interval_mean_readings) {
      s.gyro_radps = it->gyro_radps;
      s.accel_mps2 = it->accel_mps2;
    } else {
      const auto prev = std::prev(it);
      const double a = api::seconds_between(t, prev->t) / api::seconds_between(it->t, prev->t);
      s.gyro_radps = (1 - a) * prev->gyro_radps + a * it->gyro_radps;
      s.accel_mps2 = (1 - a) * prev->accel_mps2 + a * it->accel_mps2;
    }
    return s;
  }

  // Readings for (from, to]: the reading at `from` first, then those inside, then one at `to`.
  std::vector<api::ImuSample> readings(api::Time from, api::Time to) const {
    std::vector<api::ImuSample> out;
    if (imu_.empty()) return out;
    out.push_back(reading_at(from));
    for (const auto& s : imu_) {
      if (s.t > from && s.t < to) out.push_back(s);
    }
    out.push_back(reading_at(to));
    return out;
  }

  EncoderMeasurement encoder_between(api::Time from, api::Time to) const {
    EncoderMeasurement m;
    double sum_dt = 0.0;
    Eigen::Vector3d v = Eigen::Vector3d::Zero(), w = Eigen::Vector3d::Zero();
    bool still = true;
    for (auto it = twists_.rbegin(); it != twists_.rend(); ++it) {
      if (it->t_to <= from) break;
      if (it->t_to > to) continue;
      v += it->v_imu_mps * it->dt_s;
      w += it->omega_imu_radps * it->dt_s;
      sum_dt += it->dt_s;
      still = still && std::abs(it->left_rate_radps) < 0.02 && std::abs(it->right_rate_radps) < 0.02;
    }
    if (sum_dt <= 0.0) {
      // No wheel interval ended inside: the one that spans the frame, if recent.
      if (!twists_.empty() && api::seconds_between(to, twists_.back().t_to) < 0.05) {
        const auto& tw = twists_.back();
        v = tw.v_imu_mps;
        w = tw.omega_imu_radps;
        sum_dt = 1.0;
        still = std::abs(tw.left_rate_radps) < 0.02 && std::abs(tw.right_rate_radps) < 0.02;
      } else {
        return m;
      }
    } else {
      v /= sum_dt;
      w /= sum_dt;
    }
    m.valid = true;
    m.v_imu_mps = v;
    m.omega_imu_radps = w;
    m.still = still;
    m.phi = detector_.phi();
    wheel_increment(from, to, &m);
    return m;
  }

  // The IMU's displacement over (from, to] by the wheels, in the IMU frame at `from`: each wheel
  // interval's velocity times its overlap with (from, to], turned by the wheels' yaw since
  // `from`. The ticks telescope, so the increments of consecutive frames add up to the wheels'
  // whole path. Up to kMaxUncoveredS without a wheel interval (an unusable pair skipped, the
  // wheels' latest sample before `to`) go on at the neighbouring interval's velocity; a larger
  // gap (no wheels) leaves no increment.
  void wheel_increment(api::Time from, api::Time to, EncoderMeasurement* m) const {
    constexpr double kMaxUncoveredS = 0.03;
    const double span = api::seconds_between(to, from);
    if (!(span > 0.0) || twists_.empty()) return;
    auto it = twists_.end();
    while (it != twists_.begin() && std::prev(it)->t_to > from) --it;
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
    Eigen::Vector3d dp = Eigen::Vector3d::Zero();
    double end = 0.0;  // seconds after `from` covered so far
    const odometry::EncoderTwist* last = nullptr;
    for (; it != twists_.end(); ++it) {
      const double b = api::seconds_between(it->t_to, from);
      const double t0 = std::max(b - it->dt_s, 0.0), t1 = std::min(b, span);
      const double dt = t1 - t0;
      if (dt <= 0.0) continue;
      if (t0 - end > kMaxUncoveredS) return;  // a hole (no wheels)
      if (t0 > end + 1e-6) dp += R * (last ? last->v_imu_mps : it->v_imu_mps) * (t0 - end);
      dp += R * it->v_imu_mps * dt;
      R = R * geometry::SO3::exp(it->omega_imu_radps * dt).matrix();
      end = t1;
      last = &*it;
      if (t1 >= span) break;
    }
    if (!last || span - end > kMaxUncoveredS) return;
    if (end < span) dp += R * last->v_imu_mps * (span - end);
    m->dp_imu_m = dp;
    m->dR_imu = R;  // the rest's rotation is left out (below kMaxUncoveredS of the turn rate)
    m->increment_span_s = span;
  }

  void process_frame(const api::ImageFrame& frame) {
    const auto t0 = std::chrono::steady_clock::now();
    const double cpu0 = internal::thread_cpu_ms();
    std::uint32_t issues = pending_issues_;
    pending_issues_ = kIssueNone;
    if (last_frame_t_ && frame.t <= *last_frame_t_) {
      emit_repeat(frame.t, issues | kIssueBadTimestamp);
      return;
    }
    // Front end: KLT.
    const klt::TrackedFrame tf = tracker_.track(frame);
    const double klt_ms = ms_since(t0);
    const double klt_cpu_ms = internal::thread_cpu_ms() - cpu0;
    switch (tf.stats.status) {
      case klt::FrameStatus::kOk: break;
      case klt::FrameStatus::kTextureless: issues |= kIssueBlackImage; break;
      case klt::FrameStatus::kBadImage: issues |= kIssueBlackImage; break;
      case klt::FrameStatus::kSizeMismatch: issues |= kIssueSizeMismatch; break;
    }
    if (frame.depth.empty() || tf.stats.with_depth == 0) issues |= kIssueNoDepth;
    if (tf.tracks.size() < 20) issues |= kIssueFewFeatures;

    const auto t1 = std::chrono::steady_clock::now();
    FramePacket packet;
    packet.t = frame.t;
    packet.features.reserve(tf.tracks.size());
    for (const auto& tr : tf.tracks) {
      internal::FeatureObservation o;
      o.id = tr.id;
      o.xy = tr.xy_normalized;
      o.uv_px = tr.uv_px;
      o.depth_m = tr.depth_m;
      packet.features.push_back(o);
    }
    if (last_frame_t_) {
      packet.imu = readings(*last_frame_t_, frame.t);
    } else if (!imu_.empty()) {
      packet.imu.push_back(reading_at(frame.t));
    }
    if (imu_.empty() || imu_.back().t < frame.t + (-0.02)) issues |= kIssueImuGap;
    if (have_wheels_ && last_frame_t_) packet.encoder = encoder_between(*last_frame_t_, frame.t);
    packet.issues = issues;
    last_frame_t_ = frame.t;
    // Old IMU readings are kept for 2 s (propagation from the window's latest state).
    while (imu_.size() > 2 && imu_.front().t < frame.t + (-2.0)) imu_.pop_front();
    const double pre_ms = ms_since(t1);

    // Back end: in step, or queued for the window thread.
    WindowState state;
    double solve_ms = 0.0, solve_cpu_ms = 0.0;
    if (options_.synchronous) {
      state = estimator_->process(packet);
      {
        std::lock_guard<std::mutex> lock(mutex_);
        init_counters_ = InitCounters::of(estimator_->init_stats());
      }
      solve_ms = state.solve_ms;
      solve_cpu_ms = state.solve_cpu_ms;
    } else {
      {
        std::unique_lock<std::mutex> lock(mutex_);
        space_.wait(lock, [&] { return queue_.size() < static_cast<std::size_t>(options_.queue_capacity); });
        queue_.push_back(packet);
      }
      work_.notify_one();
      std::lock_guard<std::mutex> lock(mutex_);
      state = latest_;
      solve_ms = latest_.solve_ms;
      solve_cpu_ms = latest_.solve_cpu_ms;
      // What the window ran into since the last estimate: reported with this frame's.
      state.issues = window_issues_;
      window_issues_ = kIssueNone;
    }
    const auto t2 = std::chrono::steady_clock::now();
    // IMU-rate propagation from the window's latest state to this frame.
    if (state.t < frame.t && (state.state == TrackingState::kTracking || state.state == TrackingState::kLost)) {
      ImuPreintegration pre(state.t, state.gyro_bias_radps, state.accel_bias_mps2, imu_options_);
      const auto r = readings(state.t, frame.t);
      if (!r.empty()) {
        pre.set_start_reading(r.front().gyro_radps, r.front().accel_mps2);
        for (std::size_t i = 1; i < r.size(); ++i) pre.add(r[i]);
      }
      geometry::SO3 R;
      Eigen::Vector3d p, v;
      pre.predict(state.R_world_imu, state.p_world_imu, state.v_world_mps, Eigen::Vector3d(0.0, 0.0, -9.81), &R, &p, &v);
      state.R_world_imu = R;
      state.p_world_imu = p;
      state.v_world_mps = v;
    }
    const double prop_ms = ms_since(t2);

    Estimate e;
    e.t = frame.t;
    e.state = state.state;
    Eigen::Isometry3d T_world_imu = Eigen::Isometry3d::Identity();
    T_world_imu.linear() = state.R_world_imu.matrix();
    T_world_imu.translation() = state.p_world_imu;
    e.T_world_body = T_world_imu * T_imu_body_;
    e.T_world_camera = T_world_imu * T_imu_camera_;
    e.v_world_body_mps = state.v_world_mps;
    e.gyro_bias_radps = state.gyro_bias_radps;
    e.accel_bias_mps2 = state.accel_bias_mps2;
    e.issues = issues | state.issues;
    if (!finite(e.T_world_body) || !e.v_world_body_mps.allFinite()) {
      // Never a NaN pose: the last good one, flagged.
      e.T_world_body = last_good_.T_world_body;
      e.T_world_camera = last_good_.T_world_camera;
      e.v_world_body_mps.setZero();
      e.issues |= kIssueOptimizerFailed;
    }
    const auto& slip = detector_.state();
    e.slip_factor = slip.phi;
    e.slipping = slip.slipping;
    e.yaw_rate_diff_radps = slip.yaw_rate_diff_radps;
    e.keyframe = options_.synchronous && state.keyframe;
    e.features.points = static_cast<int>(tf.tracks.size());
    e.features.point_matches = state.features_in_window;
    e.frame_ms = klt_ms + pre_ms + prop_ms;
    // Wall times, and the CPU times of the same work on its thread (the machine is shared).
    e.stages = {{"klt", klt_ms},         {"preintegration", pre_ms + prop_ms}, {"solve", solve_ms},
                {"klt_cpu", klt_cpu_ms}, {"solve_cpu", solve_cpu_ms}};
    if (e.state == TrackingState::kTracking || e.state == TrackingState::kLost) {
      detector_.set_gyro_bias(state.gyro_bias_radps);
    }
    // A blind camera (a black or uniform frame: a covered lens): the IMU and the wheels carry
    // the pose on, but that is a prediction, not tracking (a robot must stop when in doubt).
    if ((e.issues & kIssueBlackImage) && e.state == TrackingState::kTracking) e.state = TrackingState::kLost;
    if (kidnapped_ && e.state == TrackingState::kTracking) e.state = TrackingState::kLost;
    last_good_ = e;
    if (loop_) feed_loop_closure(frame, e);
    publish(std::move(e));
  }

  void emit_repeat(api::Time t, std::uint32_t issues) {
    Estimate e = last_good_;
    e.t = t;
    e.issues = issues;
    e.stages.clear();
    e.frame_ms = 0.0;
    publish(std::move(e));
  }

  // Keyframes for loop closure: a tracked frame once the camera moved or turned enough since
  // the last one, or a second passed (a robot that stopped at a place it knows gets more
  // chances to recognize it: the looped scenarios end standing at their start; the window's own
  // keyframes are chosen for parallax and leave it unannounced). Lost frames that can see ask
  // for relocalization, every tenth; after a loss (a covered lens), the tracked frames ask
  // every third until one relocalizes or kReanchorWindowS passed: the window tracks on from its
  // prediction through the loss, and the map re-anchors it. The prior is the window's own pose,
  // its bounds grown with the motion since the loss (loop::relocalization_bounds).
  void feed_loop_closure(const api::ImageFrame& frame, const Estimate& e) {
    const bool blind = (e.issues & kIssueBlackImage) != 0;
    const std::optional<api::Time> previous_t = std::exchange(last_frame_seen_t_, frame.t);
    if (e.state == TrackingState::kLost || loss_) {
      // The motion predicted since the last tracked frame before the loss.
      if (!loss_) {
        loss_ = Loss{};
        loss_->since = frame.t;
        loss_->last_pose = last_tracked_pose_.value_or(e.T_world_camera);
        // That frame becomes a keyframe (unless one is close): the map then holds the view the
        // camera had when it lost sight, the one it will most likely see again first (the
        // floor ahead does not match across more than a few decimetres).
        if (last_tracked_frame_ && last_loop_keyframe_ &&
            (last_loop_keyframe_->inverse() * last_tracked_frame_->T_world_camera).translation().norm() >= 0.05) {
          last_loop_keyframe_ = last_tracked_frame_->T_world_camera;
          last_loop_keyframe_t_ = last_tracked_frame_->t;
          loop_->add_keyframe(std::move(*last_tracked_frame_));
        }
        last_tracked_frame_.reset();
      }
      const Eigen::Isometry3d d = loss_->last_pose.inverse() * e.T_world_camera;
      loss_->travelled_m += d.translation().norm();
      loss_->turned_rad += Eigen::AngleAxisd(d.linear()).angle();
      loss_->last_pose = e.T_world_camera;
      if (e.state == TrackingState::kLost) loss_->seen_since_s = 0.0;
    }
    const auto probe = [&] {
      loop::LoopKeyFrameInput p;
      p.t = frame.t;
      p.T_world_camera = e.T_world_camera;
      p.image = frame;
      p.prior_bounds = loop::relocalization_bounds(loss_->travelled_m, loss_->turned_rad);
      p.no_prior = kidnapped_;
      p.match_before = loss_->since;
      loop_->relocalize_async(std::move(p));
    };
    if (e.state == TrackingState::kTracking) {
      lost_frames_ = 0;
      last_tracked_pose_ = e.T_world_camera;
      if (loss_) {
        if (previous_t) loss_->seen_since_s += api::seconds_between(frame.t, *previous_t);
        if (loss_->seen_since_s > kReanchorWindowS) {
          loss_.reset();  // no mapped place in sight: loops may still find it later
        } else if (loss_->tracked_frames++ % 3 == 0) {
          // The probes search the keyframes of before the loss only (match_before): the ones
          // made since, at the pose carried through the loss, cannot re-anchor the frame on
          // themselves, so keyframes go on to the loop closer meanwhile (until 2026-12-12 they
          // stopped for the window, which was 5 s: a place mapped before the loss and seen 8.5 s
          // after it, od_cuboid cover 95-101, was never relocalized).
          probe();
        }
      }
      last_tracked_frame_ = loop::LoopKeyFrameInput{};
      last_tracked_frame_->t = frame.t;
      last_tracked_frame_->T_world_camera = e.T_world_camera;
      last_tracked_frame_->image = frame;  // shares the pixels
      const bool first = !last_loop_keyframe_;
      const Eigen::Isometry3d d = first ? Eigen::Isometry3d::Identity() : last_loop_keyframe_->inverse() * e.T_world_camera;
      if (first || d.translation().norm() >= kLoopKeyframeDistanceM ||
          Eigen::AngleAxisd(d.linear()).angle() >= kLoopKeyframeAngleRad ||
          frame.t.seconds() - last_loop_keyframe_t_.seconds() >= kLoopKeyframeIntervalS) {
        loop::LoopKeyFrameInput kf;
        kf.t = frame.t;
        kf.T_world_camera = e.T_world_camera;
        kf.image = frame;  // shares the pixels; ORB runs on the loop thread
        loop_->add_keyframe(std::move(kf));
        last_loop_keyframe_ = e.T_world_camera;
        last_loop_keyframe_t_ = frame.t;
      }
    } else if (e.state == TrackingState::kLost && !blind && lost_frames_++ % 10 == 0) {
      probe();
    }
  }

  // Out with the loop closure's correction (the window keeps its own frame).
  void publish(Estimate e) {
    if (loop_) {
      loop_->correct(&e);
      if (e.loop && e.loop->kind == LoopCorrection::Kind::kRelocalization) {
        e.relocalized = true;  // re-anchored on a mapped place (relocalize_async)
        loss_.reset();
        kidnapped_ = false;
      }
    }
    if (on_estimate_) on_estimate_(e);
  }

  void run_window() {
    for (;;) {
      FramePacket packet;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        work_.wait(lock, [&] { return stop_ || !queue_.empty(); });
        if (queue_.empty()) return;  // stop_ and drained
        packet = std::move(queue_.front());
        queue_.pop_front();
      }
      space_.notify_one();
      const WindowState s = estimator_->process(packet);
      std::lock_guard<std::mutex> lock(mutex_);
      latest_ = s;
      init_counters_ = InitCounters::of(estimator_->init_stats());
      // The window's own findings; the front-end bits of that (older) frame were reported with it.
      window_issues_ |= s.issues & kWindowIssues;
    }
  }

  void stop_worker() {
    if (!worker_.joinable()) return;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    work_.notify_all();
    worker_.join();
  }

  ImsOptions options_;
  api::Calibration calibration_;
  EstimateCallback on_estimate_;
  klt::Tracker tracker_;
  odometry::SlipDetector detector_;
  odometry::EncoderTwistOptions twist_options_;
  ImuOptions imu_options_;
  Eigen::Isometry3d T_imu_camera_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_imu_body_ = Eigen::Isometry3d::Identity();
  std::unique_ptr<Estimator> estimator_;

  // Push thread.
  std::deque<api::ImuSample> imu_;
  double nominal_imu_dt_ = 0.0;
  std::deque<odometry::EncoderTwist> twists_;
  std::optional<api::WheelSample> last_wheels_;
  bool have_wheels_ = false;
  std::deque<api::ImageFrame> pending_frames_;
  std::optional<api::Time> last_frame_t_;
  std::uint32_t pending_issues_ = kIssueNone;
  Estimate last_good_;  // without the loop correction
  bool finished_ = false;
  std::unique_ptr<loop::LoopCloser> loop_;  // null: loop closure off
  std::optional<Eigen::Isometry3d> last_loop_keyframe_;
  int lost_frames_ = 0;
  std::optional<Eigen::Isometry3d> last_tracked_pose_;  // the window's own frame
  std::optional<loop::LoopKeyFrameInput> last_tracked_frame_;  // made a keyframe when a loss starts
  std::optional<api::Time> last_frame_seen_t_;
  /// A loss not yet re-anchored: the motion predicted since the last tracked frame (m, rad), the
  /// time tracked since the frames could see again (s), tracked frames since.
  struct Loss {
    api::Time since;  // the first lost frame: probes search the keyframes stamped before it
    Eigen::Isometry3d last_pose = Eigen::Isometry3d::Identity();
    double travelled_m = 0.0, turned_rad = 0.0, seen_since_s = 0.0;
    int tracked_frames = 0;
  };
  std::optional<Loss> loss_;
  bool kidnapped_ = false;  // an IMU gap over kKidnapImuGapS since the last relocalization
  static constexpr double kKidnapImuGapS = 1.0;
  static constexpr double kReanchorWindowS = 20.0;
  static constexpr double kLoopKeyframeDistanceM = 0.25;
  static constexpr double kLoopKeyframeAngleRad = 0.26;  // 15 degrees
  static constexpr double kLoopKeyframeIntervalS = 1.0;
  api::Time last_loop_keyframe_t_;

  // Shared with the window thread.
  mutable std::mutex mutex_;
  std::condition_variable work_, space_;
  std::deque<FramePacket> queue_;
  WindowState latest_;
  // The initialization's counters (stats.json), copied after each window step (mutex_).
  struct InitCounters {
    int method = 0, attempts = 0, refused_slip = 0, pairs_rejected = 0, refused_bias = 0, refused_alignment = 0;
    static InitCounters of(const internal::InitStats& s) {
      return {static_cast<int>(s.method), s.attempts,     s.refused_slip,
              s.pairs_rejected,           s.refused_bias, s.refused_alignment};
    }
  };
  InitCounters init_counters_;
  static constexpr std::uint32_t kWindowIssues = kIssueInitFailed | kIssueOptimizerFailed | kIssueInitBiasPrior;
  std::uint32_t window_issues_ = kIssueNone;  // under mutex_: window issues not yet reported
  bool stop_ = false;
  std::thread worker_;
};

}  // namespace

std::unique_ptr<System> create_ims_system(const ImsOptions& options, const api::Calibration& calibration,
                                          EstimateCallback on_estimate) {
  return std::make_unique<ImsSystem>(options, calibration, std::move(on_estimate));
}

}  // namespace slam::vio
