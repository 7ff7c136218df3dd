#pragma once
// Internal: the sliding-window estimator of IMS-VSLAM (paper section 3.2, Eq. 10). It is fed one
// FramePacket per camera frame (features, the IMU readings since the previous frame, the encoder
// measurement and phi_k) and keeps ~10 keyframes plus the newest frame in one Ceres problem:
// IMU preintegration factors, encoder velocity factors weighted by phi_k, inverse-depth
// reprojection factors with a Huber loss, and the marginalization prior. Single-threaded: the
// System runs it on its own thread (or in step). See docs/ims.md.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <deque>
#include <limits>
#include <map>
#include <memory>
#include <vector>

#include "api/samples.hpp"
#include "slam/core/system.hpp"
#include "slam/geometry/so3.hpp"
#include "initializer.hpp"
#include "slam/vio/preintegration.hpp"

namespace slam::vio::internal {

struct PriorInfo;
}  // namespace slam::vio::internal
namespace ceres {
class LossFunction;
}
namespace slam::vio::internal {

struct FeatureObservation {
  std::uint64_t id = 0;
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();     ///< undistorted normalized coordinates
  Eigen::Vector2d uv_px = Eigen::Vector2d::Zero();  ///< pixel position (parallax)
  double depth_m = std::numeric_limits<double>::quiet_NaN();  ///< from a depth image, or NaN
};

/// What the wheels say about one frame interval.
struct EncoderMeasurement {
  bool valid = false;                                ///< usable wheel intervals covered it
  Eigen::Vector3d v_imu_mps = Eigen::Vector3d::Zero();  ///< IMU velocity in the IMU frame
  Eigen::Vector3d omega_imu_radps = Eigen::Vector3d::Zero();  ///< the wheels' turn rate, IMU frame
  double phi = 1.0;                                  ///< slip factor phi_k at the frame
  /// The wheels' IMU displacement over (previous frame, t], in the IMU frame at the previous
  /// frame, and the wheels' IMU rotation over it; increment_span_s 0: no increment.
  Eigen::Vector3d dp_imu_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d dR_imu = Eigen::Matrix3d::Identity();
  double increment_span_s = 0.0;
  bool still = false;                                ///< the wheels stood still
};

struct FramePacket {
  api::Time t;
  std::vector<FeatureObservation> features;
  /// Readings covering (previous frame, t]: the first one is the reading valid at the previous
  /// frame's stamp (its stamp is that stamp), the last one is stamped t.
  std::vector<api::ImuSample> imu;
  EncoderMeasurement encoder;
  std::uint32_t issues = kIssueNone;
};

struct EstimatorOptions {
  ImuOptions imu;
  Eigen::Isometry3d T_imu_camera = Eigen::Isometry3d::Identity();
  double focal_px = 615.0;          ///< for the reprojection weight and parallax
  double pixel_sigma_px = 1.5;      ///< reprojection noise (px)
  double huber_px = 2.0;            ///< Huber threshold on the reprojection error (px)
  int window_keyframes = 10;        ///< keyframes in the window (plus the newest frame)
  double keyframe_parallax_px = 12.0;  ///< mean parallax to the last keyframe for a new one (px)
  double keyframe_max_interval_s = 0.5;  ///< a keyframe at least this often (s)
  int keyframe_min_common = 30;     ///< fewer common tracks with the last keyframe: keyframe
  /// Encoder weight: 0 "slip" (phi_k), 1 "fixed" (phi_k = 1), 2 "off" (no encoder factor).
  int encoder_mode = 0;
  /// Encoder velocity noise in the IMU frame (forward, lateral, vertical) (m/s).
  Eigen::Vector3d encoder_sigma_mps = Eigen::Vector3d(0.02, 0.02, 0.02);
  double min_phi_for_init = 0.8;    ///< refuse to initialize below this phi_k
  double rest_gyro_tolerance_radps = 0.05;  ///< at rest: gyro within this of its mean
  double rest_accel_tolerance_mps2 = 0.3;   ///< at rest: |accel| within this of its mean
  double rest_parallax_px = 1.0;    ///< at rest: mean feature motion below this per frame (px)
  double min_rest_s = 0.3;          ///< rest needed before a static initialization (s)
  // Moving-start initialization (no rest, or a rest shorter than min_rest_s; with wheels):
  // frames are buffered with their tracks and IMU, one per init_parallax_px of translation
  // parallax, until init_pairs visual rotations are in; then gyro bias, velocity and gravity.
  int init_pairs = 6;               ///< frame pairs with a visual rotation before solving
  double init_parallax_px = 20.0;   ///< rotation-compensated mean parallax of a pair (px)
  int init_min_inliers = 25;        ///< essential-matrix inliers of a pair
  double init_max_pair_s = 0.6;     ///< a pair without enough parallax by then restarts the buffer (s)
  double init_max_rotation_error_rad = 0.05;  ///< visual vs gyro rotation of a pair (gross error)
  GyroBiasOptions init_bias;        ///< the bias fit's checks (see initializer.hpp)
  AlignmentOptions init_alignment;  ///< the gravity and encoder-scale checks (see initializer.hpp)
  /// Moving this long without a visual gyro bias (sparse scene, turning in place): initialize
  /// from one frame with the rest's bias or zero, flagged kIssueInitBiasPrior (s).
  double init_max_wait_s = 2.0;
  /// The same after this long without init_min_inliers tracks in the frames (a bare floor: no
  /// pair can come; waiting longer only loses the start) (s).
  double init_max_wait_untracked_s = 0.25;
  int max_iterations = 8;           ///< Ceres iterations per solve
  double max_solve_s = 0.05;        ///< Ceres time limit per solve (s)
  double max_reprojection_px = 4.0;  ///< features beyond this after a solve are dropped (px)
  double min_depth_m = 0.15, max_depth_m = 40.0;  ///< accepted point depths (m)
  /// A track whose depth was marginalized with the oldest frame restarts at its next new
  /// observation. false: it moves its anchor to the next window frame, as VINS-Mono does, which
  /// counts its observations in the window again in every later prior: the prior grows
  /// overconfident in the frames' relative rotations and holds the gyro bias about the vertical
  /// where its first seconds put it (docs/ims.md, "Marginalized tracks").
  bool restart_marginalized_tracks = true;
  /// After each solve with a prior, turn the window about the vertical and shift it so that its
  /// oldest frame keeps the heading and position it had (VINS-Mono's re-anchoring). false: the
  /// prior alone holds the 4 unobservable directions, and the window wanders along them.
  bool hold_gauge = true;
  /// The rest's gyro bias as a prior on the first window frame while it is in the window
  /// (sigma: gyro noise density / sqrt(rest length) times this); 0: none.
  double rest_bias_prior_scale = 1.0;
  /// The wheels' turn rate against the gyro's about the body's vertical, on each frame's gyro
  /// bias where the encoder factor is (weighted by phi_k like it): the one measurement of the
  /// bias about the vertical besides the camera's rotations. Its noise density (rad/s*sqrt(s)):
  /// the default is the simulator's 4096-count encoders at 100 Hz (1.8e-3: the rate's
  /// quantization, wheel radius / track width); 0: no such factor.
  double wheel_turn_rate_density = 1.8e-3;
  /// The body's z axis (the wheels' turn axis) in the IMU frame.
  Eigen::Vector3d body_up_imu = Eigen::Vector3d::UnitZ();
  /// The wheels' IMU displacement between consecutive window frames against their poses (the
  /// encoder increment factor, weighted by phi_k like the velocity factor): per axis sigma =
  /// sqrt(floor^2 + (fraction * distance)^2). The fraction stands for the wheel radius and track
  /// width errors and skid, the floor for the ticks' quantization (the defaults: the simulator's
  /// 4096-count encoders, 0.13 mm a tick, and 0.2%). fraction <= 0: no such factor.
  double encoder_increment_sigma_m = 3e-4;
  double encoder_increment_fraction = 2e-3;
  /// Huber threshold on the whitened increment residual (a slip before phi_k falls); 0: none.
  double encoder_increment_huber = 3.0;
  /// A start at rest on a level floor: the body's up axis is gravity's, so the specific force's
  /// difference from it is the accelerometer bias, a prior on the first frame's with sigma =
  /// g * level_start_sigma_rad (the floor's slope). Without it the bias and the tilt are one
  /// unknown until the first turn (the simulator's 0.02 m/s^2 bias: a 2 mrad pitch on the
  /// first leg). 0: gravity from the specific force alone.
  double level_start_sigma_rad = 3e-3;
};

/// The estimate of the newest frame after a step.
struct WindowState {
  api::Time t;
  TrackingState state = TrackingState::kNotInitialized;
  geometry::SO3 R_world_imu;
  Eigen::Vector3d p_world_imu = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_world_mps = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_bias_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_bias_mps2 = Eigen::Vector3d::Zero();
  bool keyframe = false;
  int features_in_window = 0;  ///< points with a depth in the problem
  int tracked = 0;             ///< tracks of this frame
  double solve_ms = 0.0;      ///< wall time of the window step (ms)
  double solve_cpu_ms = 0.0;  ///< CPU time of the window step on its thread (ms)
  std::uint32_t issues = kIssueNone;
};

/// How the initialization went (tests, diagnostics).
struct InitStats {
  enum class Method { kNone, kRest, kMoving, kMovingBiasPrior };
  Method method = Method::kNone;
  int attempts = 0;             ///< bias + alignment solves over a full buffer
  int refused_slip = 0;         ///< moving frames refused because phi_k < min_phi_for_init
  int pairs_rejected = 0;       ///< frame pairs without a usable visual rotation
  int refused_bias = 0;         ///< bias fits refused (inconsistent rotations, not determined)
  int refused_alignment = 0;    ///< alignments refused (gravity magnitude, encoder scale)
  const char* last_refusal = "";
  GyroBiasResult bias;          ///< the accepted (or last) bias fit
  AlignmentResult alignment;    ///< the accepted (or last) alignment
};

/// CPU time consumed by the calling thread (ms).
double thread_cpu_ms();

class Estimator {
 public:
  explicit Estimator(const EstimatorOptions& options);
  ~Estimator();
  Estimator(const Estimator&) = delete;
  Estimator& operator=(const Estimator&) = delete;

  WindowState process(const FramePacket& packet);
  const WindowState& last() const { return last_; }
  const InitStats& init_stats() const { return init_stats_; }

 private:
  struct Frame;
  struct Feature;
  struct Residual;

  WindowState try_initialize(const FramePacket& packet);
  WindowState try_moving_initialize(const FramePacket& packet, WindowState s, const Eigen::Vector3d& bg_prior);
  void restart_init_buffer(const FramePacket* packet, const Eigen::Vector3d& bg_prior);
  void add_frame(const FramePacket& packet, bool first);
  bool is_keyframe(const Frame& frame) const;
  void triangulate();
  double solve();
  void remove_outliers();
  void repropagate_if_needed();
  void marginalize_oldest();
  void drop_second_newest();
  void remove_frame_observations(int frame_id);
  void hold_gauge(const std::vector<double>& oldest_before);
  // The weight of a frame's wheel factors: phi_k with encoder_mode 0 (slip), 1 otherwise.
  double wheel_weight(const EncoderMeasurement& e) const { return options_.encoder_mode == 0 ? e.phi : 1.0; }
  // The up direction in the IMU frame at the rest: the body's (level start) or the mean
  // specific force's.
  Eigen::Vector3d rest_up() const;
  std::vector<Residual> build_residuals(bool only_touching_oldest);
  WindowState snapshot(const Frame& f) const;
  int index_of(int frame_id) const;
  Eigen::Vector3d point_world(const Feature& feature) const;

  EstimatorOptions options_;
  std::deque<std::unique_ptr<Frame>> frames_;
  std::map<std::uint64_t, Feature> features_;
  std::shared_ptr<PriorInfo> prior_;
  int next_frame_id_ = 0;
  WindowState last_;
  bool initialized_ = false;
  // Static initialization: readings and time at rest so far.
  double rest_s_ = 0.0;
  Eigen::Vector3d rest_gyro_sum_ = Eigen::Vector3d::Zero(), rest_accel_sum_ = Eigen::Vector3d::Zero();
  long rest_count_ = 0;
  std::vector<FeatureObservation> previous_features_;
  std::unique_ptr<FramePacket> last_rest_packet_;
  // The first frame's state when initialization succeeds.
  geometry::SO3 init_R_;
  Eigen::Vector3d init_v_ = Eigen::Vector3d::Zero(), init_bg_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d init_ba_ = Eigen::Vector3d::Zero();  // the level start's accel bias
  double accel_prior_sigma_mps2_ = 0.0;                 // its prior on the first frame (0: none)
  // The rest's gyro bias as a prior on the first window frame (while it is in the window).
  int bias_prior_frame_id_ = -1;
  double bias_prior_sigma_radps_ = 0.0;
  // Moving initialization: the buffered frames, the IMU since the newest of them.
  struct InitFrame {
    api::Time t;
    std::vector<FeatureObservation> features;
    std::unique_ptr<ImuPreintegration> pre;  // from the previous buffered frame
    EncoderMeasurement encoder;
    geometry::SO3 R_visual;  // R_imuprev_imu from the camera
  };
  std::deque<InitFrame> init_frames_;
  std::unique_ptr<ImuPreintegration> init_pending_;
  bool moving_ = false;
  api::Time moving_since_;
  api::Time init_tracked_t_;  // the last moving frame with init_min_inliers tracks
  InitStats init_stats_;
  std::unique_ptr<ceres::LossFunction> huber_;
  std::unique_ptr<ceres::LossFunction> increment_loss_;  // Huber on the encoder increments
};

}  // namespace slam::vio::internal
