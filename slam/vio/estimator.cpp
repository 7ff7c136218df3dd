#include "estimator.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>
#include <time.h>

#include "factors.hpp"

namespace slam::vio::internal {
namespace {

using geometry::SO3;

const PoseManifold kPoseManifold;

bool finite(const double* x, int n) {
  for (int k = 0; k < n; ++k) {
    if (!std::isfinite(x[k])) return false;
  }
  return true;
}

}  // namespace

struct Estimator::Frame {
  int id = 0;
  api::Time t;
  double pose[kPoseSize] = {0, 0, 0, 0, 0, 0, 1};
  double sb[kSpeedBiasSize] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  std::unique_ptr<ImuPreintegration> pre;  // from the previous frame in the window
  EncoderMeasurement encoder;
  // Over the interval(s) since the previous window frame (merged when a frame is dropped): the
  // gyro's and the wheels' turn integrals (rad), their span (s) and the smallest phi_k in them.
  Eigen::Vector3d gyro_turn = Eigen::Vector3d::Zero(), wheel_turn = Eigen::Vector3d::Zero();
  double turn_span_s = 0.0, turn_weight = 1.0;
  // The wheels' increment since the previous window frame (merged like the turns): IMU
  // displacement in that frame's IMU frame, rotation, span (s; 0: none) and smallest phi_k.
  Eigen::Vector3d enc_dp = Eigen::Vector3d::Zero();
  Eigen::Matrix3d enc_dR = Eigen::Matrix3d::Identity();
  double enc_span_s = 0.0, enc_weight = 1.0;
  bool still = false;  // IMU and image say the vehicle stands still
  bool keyframe = false;
  std::map<std::uint64_t, Eigen::Vector2d> px;  // tracks of this frame (parallax)
  std::uint32_t issues = kIssueNone;

  SO3 R() const { return SO3(Eigen::Quaterniond(pose[6], pose[3], pose[4], pose[5])); }
  Eigen::Vector3d p() const { return Eigen::Vector3d(pose[0], pose[1], pose[2]); }
  Eigen::Vector3d v() const { return Eigen::Vector3d(sb[0], sb[1], sb[2]); }
  Eigen::Vector3d bg() const { return Eigen::Vector3d(sb[3], sb[4], sb[5]); }
  Eigen::Vector3d ba() const { return Eigen::Vector3d(sb[6], sb[7], sb[8]); }
  void set(const SO3& R, const Eigen::Vector3d& p, const Eigen::Vector3d& v, const Eigen::Vector3d& bg,
           const Eigen::Vector3d& ba) {
    const Eigen::Quaterniond& q = R.quaternion();
    const double values[16] = {p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w(), v.x(), v.y(), v.z(),
                               bg.x(), bg.y(), bg.z(), ba.x(), ba.y(), ba.z()};
    std::copy(values, values + 7, pose);
    std::copy(values + 7, values + 16, sb);
  }
  Eigen::Isometry3d T_world_imu() const {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = R().matrix();
    T.translation() = p();
    return T;
  }
};

struct Estimator::Feature {
  std::uint64_t id = 0;
  int anchor_id = 0;
  Eigen::Vector2d anchor_xy = Eigen::Vector2d::Zero();
  double inv_depth = 0.0;
  bool depth_ok = false;
  std::vector<std::pair<int, Eigen::Vector2d>> obs;  // (frame id, xy); obs[0] is the anchor's
  bool in_problem() const { return depth_ok && obs.size() >= 2; }
};

struct Estimator::Residual {
  std::unique_ptr<ceres::CostFunction> cost;
  const ceres::LossFunction* loss = nullptr;
  std::vector<double*> blocks;
};

double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

Estimator::Estimator(const EstimatorOptions& options) : options_(options) {}
Estimator::~Estimator() = default;

int Estimator::index_of(int frame_id) const {
  for (std::size_t i = 0; i < frames_.size(); ++i) {
    if (frames_[i]->id == frame_id) return static_cast<int>(i);
  }
  return -1;
}

Eigen::Vector3d Estimator::point_world(const Feature& f) const {
  const int a = index_of(f.anchor_id);
  const Eigen::Vector3d P_c = Eigen::Vector3d(f.anchor_xy.x(), f.anchor_xy.y(), 1.0) / f.inv_depth;
  return frames_[a]->T_world_imu() * (options_.T_imu_camera * P_c);
}

namespace {

// Stillness of one frame interval. With enough common tracks the image decides (mean motion
// below rest_parallax_px) together with the interval's mean IMU readings (vibration, e.g. a
// MAV's running motors, averages out): no rotation beyond the rest rate, |f| close to g. Without
// tracks, every reading must stay close to the interval's mean.
bool interval_is_still(const std::vector<api::ImuSample>& imu, const std::vector<FeatureObservation>& now,
                       const std::vector<FeatureObservation>& before, const EstimatorOptions& o,
                       const Eigen::Vector3d* rest_gyro_mean) {
  if (imu.size() < 2) return false;
  Eigen::Vector3d g_mean = Eigen::Vector3d::Zero(), a_mean = Eigen::Vector3d::Zero();
  for (std::size_t i = 1; i < imu.size(); ++i) {
    g_mean += imu[i].gyro_radps;
    a_mean += imu[i].accel_mps2;
  }
  g_mean /= static_cast<double>(imu.size() - 1);
  a_mean /= static_cast<double>(imu.size() - 1);
  if (std::abs(a_mean.norm() - 9.81) > 2.0 * o.rest_accel_tolerance_mps2) return false;
  if (rest_gyro_mean && (g_mean - *rest_gyro_mean).norm() > o.rest_gyro_tolerance_radps) return false;
  if (g_mean.norm() > 0.25) return false;  // turning on the spot (no gyro bias is that large)
  std::map<std::uint64_t, Eigen::Vector2d> prev;
  for (const auto& f : before) prev[f.id] = f.uv_px;
  double sum = 0.0;
  int n = 0;
  for (const auto& f : now) {
    const auto it = prev.find(f.id);
    if (it == prev.end()) continue;
    sum += (f.uv_px - it->second).norm();
    ++n;
  }
  if (n >= 5) return sum / n <= o.rest_parallax_px;
  const double a_norm = a_mean.norm();
  for (std::size_t i = 1; i < imu.size(); ++i) {
    if ((imu[i].gyro_radps - g_mean).norm() > o.rest_gyro_tolerance_radps) return false;
    if (std::abs(imu[i].accel_mps2.norm() - a_norm) > o.rest_accel_tolerance_mps2) return false;
  }
  return true;
}

}  // namespace

WindowState Estimator::try_initialize(const FramePacket& packet) {
  WindowState s;
  s.t = packet.t;
  s.tracked = static_cast<int>(packet.features.size());
  s.issues = packet.issues;
  if (packet.imu.size() < 2) {  // the first frame, or no IMU: nothing to judge from yet
    s.state = TrackingState::kNotInitialized;
    return s;
  }
  const Eigen::Vector3d rest_gyro = rest_count_ > 0 ? Eigen::Vector3d(rest_gyro_sum_ / static_cast<double>(rest_count_))
                                                    : Eigen::Vector3d::Zero();
  const bool imu_still = interval_is_still(packet.imu, packet.features, previous_features_, options_,
                                           rest_count_ > 0 ? &rest_gyro : nullptr);
  const bool wheels_still = !packet.encoder.valid || packet.encoder.still;
  const bool use_encoder = options_.encoder_mode != 2 && packet.encoder.valid;
  const double phi = wheel_weight(packet.encoder);
  if (imu_still && wheels_still) {
    for (std::size_t i = 1; i < packet.imu.size(); ++i) {
      rest_gyro_sum_ += packet.imu[i].gyro_radps;
      rest_accel_sum_ += packet.imu[i].accel_mps2;
      ++rest_count_;
    }
    if (!packet.imu.empty()) rest_s_ += api::seconds_between(packet.imu.back().t, packet.imu.front().t);
    last_rest_packet_ = std::make_unique<FramePacket>(packet);
    restart_init_buffer(nullptr, rest_gyro);  // a moving start begins again after the rest
    s.state = rest_count_ > 0 ? TrackingState::kInitializing : TrackingState::kNotInitialized;
    if (rest_count_ > 0) {
      // Held at rest: roll and pitch from gravity (the level start: the body level), yaw 0, at
      // the origin, not moving.
      s.R_world_imu = SO3(Eigen::Quaterniond::FromTwoVectors(rest_up(), Eigen::Vector3d::UnitZ()));
      s.gyro_bias_radps = rest_gyro_sum_ / static_cast<double>(rest_count_);
    }
    return s;
  }
  // Moving. Refuse while the wheels slip (the encoder is the scale anchor), and retry.
  if (use_encoder && phi < options_.min_phi_for_init) {
    restart_init_buffer(nullptr, rest_gyro);  // the buffered encoder velocities are suspect
    ++init_stats_.refused_slip;
    init_stats_.last_refusal = "slipping";
    s.issues |= kIssueInitFailed;
    s.state = rest_count_ > 0 ? TrackingState::kInitializing : TrackingState::kNotInitialized;
    s.R_world_imu = last_.R_world_imu;
    return s;
  }
  if (rest_s_ >= options_.min_rest_s && last_rest_packet_) {
    // Static initialization: the state at the last still frame is known (v = 0, gravity from
    // the mean specific force, gyro bias from the mean rate); the motion starts from it.
    init_R_ = SO3(Eigen::Quaterniond::FromTwoVectors(rest_up(), Eigen::Vector3d::UnitZ()));
    init_v_.setZero();
    init_bg_ = rest_gyro_sum_ / static_cast<double>(rest_count_);
    if (options_.level_start_sigma_rad > 0.0) {
      // On a level floor: the body's up is gravity's; the rest of the mean specific force is the
      // accelerometer bias.
      init_ba_ = rest_accel_sum_ / static_cast<double>(rest_count_) + init_R_.inverse() * gravity_world();
      accel_prior_sigma_mps2_ = gravity_world().norm() * options_.level_start_sigma_rad;
    }
    add_frame(*last_rest_packet_, true);
    frames_.back()->still = true;
    bias_prior_frame_id_ = frames_.back()->id;
    if (options_.rest_bias_prior_scale > 0.0) {
      bias_prior_sigma_radps_ =
          options_.rest_bias_prior_scale * options_.imu.gyro_noise_density / std::sqrt(rest_s_);
    }
    add_frame(packet, false);
    initialized_ = true;
    init_stats_.method = InitStats::Method::kRest;
    return s;
  }
  if (use_encoder) return try_moving_initialize(packet, s, rest_gyro);
  // Moving, no rest seen before and no wheels: this pipeline initializes only from rest or
  // with the encoders; wait for the next rest.
  rest_s_ = 0.0;
  rest_count_ = 0;
  rest_gyro_sum_.setZero();
  rest_accel_sum_.setZero();
  last_rest_packet_.reset();
  s.issues |= kIssueInitFailed;
  s.state = TrackingState::kNotInitialized;
  return s;
}

void Estimator::restart_init_buffer(const FramePacket* packet, const Eigen::Vector3d& bg_prior) {
  init_frames_.clear();
  init_pending_.reset();
  if (!packet) {
    moving_ = false;
    return;
  }
  InitFrame f;
  f.t = packet->t;
  f.features = packet->features;
  f.encoder = packet->encoder;
  init_frames_.push_back(std::move(f));
  init_pending_ = std::make_unique<ImuPreintegration>(packet->t, bg_prior, Eigen::Vector3d::Zero(), options_.imu);
}

// Moving start with wheels (docs/ims.md, "Initialization"): buffer frames one translation
// parallax apart, each pair's rotation from the camera; with init_pairs of them, the gyro bias
// from the rotations, then velocities and gravity with the encoders as the metric anchor. The
// window starts at the newest buffered frame (this one).
WindowState Estimator::try_moving_initialize(const FramePacket& packet, WindowState s, const Eigen::Vector3d& bg_prior) {
  s.state = TrackingState::kInitializing;
  if (!moving_) {
    moving_ = true;
    moving_since_ = packet.t;
    init_tracked_t_ = packet.t;
  }
  if (static_cast<int>(packet.features.size()) >= options_.init_min_inliers) init_tracked_t_ = packet.t;
  if (init_frames_.empty() || !init_pending_) {
    restart_init_buffer(&packet, bg_prior);
    return s;
  }
  if (init_pending_->dt_s() == 0.0) {
    init_pending_->set_start_reading(packet.imu.front().gyro_radps, packet.imu.front().accel_mps2);
  }
  for (std::size_t i = 1; i < packet.imu.size(); ++i) init_pending_->add(packet.imu[i]);
  init_pending_->integrate_to(packet.t);

  const Eigen::Matrix3d R_imu_cam = options_.T_imu_camera.linear();
  const SO3 dR_gyro = init_pending_->corrected_delta_R(bg_prior);
  const SO3 R_ca_cb_gyro = SO3::from_matrix(R_imu_cam.transpose() * dR_gyro.matrix() * R_imu_cam);
  VisualRotationOptions vo;
  vo.focal_px = options_.focal_px;
  vo.min_parallax_px = options_.init_parallax_px;
  vo.min_inliers = options_.init_min_inliers;
  const VisualRotation vr = relative_rotation(init_frames_.back().features, packet.features, R_ca_cb_gyro, vo);
  const SO3 R_visual = SO3::from_matrix(R_imu_cam * vr.R_ca_cb.matrix() * R_imu_cam.transpose());
  const bool agrees = vr.ok && (dR_gyro.inverse() * R_visual).log().norm() <= options_.init_max_rotation_error_rad;
  const auto fallback_due = [&] {
    return api::seconds_between(packet.t, moving_since_) >= options_.init_max_wait_s ||
           api::seconds_between(packet.t, init_tracked_t_) >= options_.init_max_wait_untracked_s;
  };
  // After init_max_wait_s without a visual bias: one frame and the prior bias, as the moving
  // start was before. Velocity from the encoders, gravity from the specific force less the
  // centripetal term w x v (the change of speed is neglected).
  const auto fall_back = [&] {
    Eigen::Vector3d f = Eigen::Vector3d::Zero(), w = Eigen::Vector3d::Zero();
    for (std::size_t i = 1; i < packet.imu.size(); ++i) {
      f += packet.imu[i].accel_mps2;
      w += packet.imu[i].gyro_radps - bg_prior;
    }
    f /= static_cast<double>(packet.imu.size() - 1);
    w /= static_cast<double>(packet.imu.size() - 1);
    const Eigen::Vector3d up = f - w.cross(packet.encoder.v_imu_mps);
    init_R_ = SO3(Eigen::Quaterniond::FromTwoVectors(up, Eigen::Vector3d::UnitZ()));
    init_v_ = init_R_ * packet.encoder.v_imu_mps;
    init_bg_ = bg_prior;
    add_frame(packet, true);
    frames_.back()->issues |= kIssueInitBiasPrior;
    initialized_ = true;
    init_stats_.method = InitStats::Method::kMovingBiasPrior;
    restart_init_buffer(nullptr, bg_prior);
  };
  if (!agrees) {
    // Not (yet) a pair. Too few common tracks, a gross disagreement with the gyro or no
    // parallax for too long: start the buffer again here.
    const bool restart = (vr.ok && !agrees) || vr.common < options_.init_min_inliers ||
                         init_pending_->dt_s() > options_.init_max_pair_s;
    if (restart) {
      ++init_stats_.pairs_rejected;
      init_stats_.last_refusal = vr.ok ? "visual rotation disagrees with the gyro" : vr.why;
      restart_init_buffer(&packet, bg_prior);
    }
    if (fallback_due()) fall_back();
    return s;
  }
  InitFrame nf;
  nf.t = packet.t;
  nf.features = packet.features;
  nf.encoder = packet.encoder;
  nf.pre = std::move(init_pending_);
  nf.R_visual = R_visual;
  init_frames_.push_back(std::move(nf));
  init_pending_ = std::make_unique<ImuPreintegration>(packet.t, bg_prior, Eigen::Vector3d::Zero(), options_.imu);
  if (static_cast<int>(init_frames_.size()) < options_.init_pairs + 1) return s;

  ++init_stats_.attempts;
  std::vector<RotationPair> pairs;
  for (std::size_t k = 1; k < init_frames_.size(); ++k) pairs.push_back({init_frames_[k].pre.get(), init_frames_[k].R_visual});
  init_stats_.bias = solve_gyro_bias(pairs, bg_prior, options_.init_bias);
  const auto refuse = [&](int* counter, const char* why) {
    ++*counter;
    init_stats_.last_refusal = why;
    init_frames_.pop_front();  // slide: retry with the next pair
    s.issues |= kIssueInitFailed;
    if (fallback_due()) fall_back();
    return s;
  };
  if (!init_stats_.bias.ok) return refuse(&init_stats_.refused_bias, init_stats_.bias.why);
  const Eigen::Vector3d bg = init_stats_.bias.gyro_bias_radps;
  std::vector<AlignmentFrame> af;
  for (std::size_t k = 0; k < init_frames_.size(); ++k) {
    InitFrame& f = init_frames_[k];
    if (f.pre) f.pre->repropagate(bg, Eigen::Vector3d::Zero());
    const double w = wheel_weight(f.encoder);
    af.push_back({f.pre.get(), f.encoder.v_imu_mps, f.encoder.valid ? w : 0.0});
  }
  AlignmentOptions ao = options_.init_alignment;
  ao.encoder_sigma_mps = options_.encoder_sigma_mps;
  init_stats_.alignment = align_velocity_gravity(af, bg, ao);
  const AlignmentResult& al = init_stats_.alignment;
  if (!al.ok) return refuse(&init_stats_.refused_alignment, al.why);
  // World: gravity along -z, yaw of the first buffered frame; the window starts at the newest.
  const SO3 R_world_imu0(Eigen::Quaterniond::FromTwoVectors(-al.g_imu0, Eigen::Vector3d::UnitZ()));
  init_R_ = R_world_imu0 * al.R_imu0_imuk.back();
  init_v_ = init_R_ * al.v_imu_mps.back();
  init_bg_ = bg;
  add_frame(packet, true);
  initialized_ = true;
  init_stats_.method = InitStats::Method::kMoving;
  restart_init_buffer(nullptr, bg);
  return s;
}

Eigen::Vector3d Estimator::rest_up() const {
  if (options_.level_start_sigma_rad > 0.0) return options_.body_up_imu;
  return rest_accel_sum_ / static_cast<double>(rest_count_);
}

void Estimator::add_frame(const FramePacket& packet, bool first) {
  auto f = std::make_unique<Frame>();
  f->id = next_frame_id_++;
  f->t = packet.t;
  f->encoder = packet.encoder;
  f->issues = packet.issues;
  if (first) {
    f->set(init_R_, Eigen::Vector3d::Zero(), init_v_, init_bg_, init_ba_);
  } else {
    const Frame& prev = *frames_.back();
    f->pre = std::make_unique<ImuPreintegration>(prev.t, prev.bg(), prev.ba(), options_.imu);
    if (!packet.imu.empty()) f->pre->set_start_reading(packet.imu.front().gyro_radps, packet.imu.front().accel_mps2);
    for (std::size_t i = 1; i < packet.imu.size(); ++i) f->pre->add(packet.imu[i]);
    if (packet.encoder.valid && f->pre->dt_s() > 0.0) {
      f->turn_span_s = f->pre->dt_s();
      f->gyro_turn = f->pre->mean_gyro_radps() * f->turn_span_s;
      f->wheel_turn = packet.encoder.omega_imu_radps * f->turn_span_s;
      f->turn_weight = wheel_weight(packet.encoder);
    }
    if (packet.encoder.valid && packet.encoder.increment_span_s > 0.0) {
      f->enc_dp = packet.encoder.dp_imu_m;
      f->enc_dR = packet.encoder.dR_imu;
      f->enc_span_s = packet.encoder.increment_span_s;
      f->enc_weight = wheel_weight(packet.encoder);
    }
    SO3 R;
    Eigen::Vector3d p, v;
    f->pre->predict(prev.R(), prev.p(), prev.v(), gravity_world(), &R, &p, &v);
    f->set(R, p, v, prev.bg(), prev.ba());
    const Eigen::Vector3d bg = prev.bg();
    f->still = interval_is_still(packet.imu, packet.features, previous_features_, options_, &bg) &&
               (!packet.encoder.valid || packet.encoder.still);
  }
  for (const auto& o : packet.features) {
    f->px[o.id] = o.uv_px;
    auto it = features_.find(o.id);
    if (it == features_.end()) {
      Feature nf;
      nf.id = o.id;
      nf.anchor_id = f->id;
      nf.anchor_xy = o.xy;
      if (std::isfinite(o.depth_m) && o.depth_m > options_.min_depth_m && o.depth_m < options_.max_depth_m) {
        nf.inv_depth = 1.0 / o.depth_m;
        nf.depth_ok = true;
      }
      nf.obs.emplace_back(f->id, o.xy);
      features_.emplace(o.id, std::move(nf));
    } else {
      it->second.obs.emplace_back(f->id, o.xy);
    }
  }
  f->keyframe = first || is_keyframe(*f);
  frames_.push_back(std::move(f));
}

bool Estimator::is_keyframe(const Frame& f) const {
  const Frame* kf = nullptr;
  for (auto it = frames_.rbegin(); it != frames_.rend(); ++it) {
    if ((*it)->keyframe) {
      kf = it->get();
      break;
    }
  }
  if (!kf) return true;
  if (api::seconds_between(f.t, kf->t) >= options_.keyframe_max_interval_s) return true;
  double sum = 0.0;
  int n = 0;
  for (const auto& [id, uv] : f.px) {
    const auto it = kf->px.find(id);
    if (it == kf->px.end()) continue;
    sum += (uv - it->second).norm();
    ++n;
  }
  if (n < options_.keyframe_min_common) return true;
  return sum / n >= options_.keyframe_parallax_px;
}

void Estimator::triangulate() {
  for (auto& [id, f] : features_) {
    if (f.depth_ok || f.obs.size() < 2) continue;
    const int a = index_of(f.anchor_id);
    if (a < 0) continue;
    const Eigen::Isometry3d T_world_ca = frames_[a]->T_world_imu() * options_.T_imu_camera;
    // DLT in the anchor camera: each view j gives x_j cross (R_ja P + t_ja) = 0.
    Eigen::MatrixXd A(2 * f.obs.size(), 4);
    double max_angle = 0.0;
    const Eigen::Vector3d ray_a = Eigen::Vector3d(f.anchor_xy.x(), f.anchor_xy.y(), 1.0).normalized();
    for (std::size_t k = 0; k < f.obs.size(); ++k) {
      const int j = index_of(f.obs[k].first);
      const Eigen::Isometry3d T_cj_ca =
          (frames_[j]->T_world_imu() * options_.T_imu_camera).inverse() * T_world_ca;
      Eigen::Matrix<double, 3, 4> P;
      P.leftCols<3>() = T_cj_ca.linear();
      P.col(3) = T_cj_ca.translation();
      const Eigen::Vector2d& x = f.obs[k].second;
      A.row(2 * k) = x.x() * P.row(2) - P.row(0);
      A.row(2 * k + 1) = x.y() * P.row(2) - P.row(1);
      const Eigen::Vector3d ray_j = T_cj_ca.linear().transpose() * Eigen::Vector3d(x.x(), x.y(), 1.0).normalized();
      max_angle = std::max(max_angle, std::acos(std::clamp(ray_a.dot(ray_j), -1.0, 1.0)));
    }
    if (max_angle < 0.02) continue;  // ~1 degree of parallax at least
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
    const Eigen::Vector4d X = svd.matrixV().col(3);
    if (std::abs(X[3]) < 1e-12) continue;
    const Eigen::Vector3d P_ca = X.head<3>() / X[3];
    if (!(P_ca.z() > options_.min_depth_m && P_ca.z() < options_.max_depth_m)) continue;
    f.inv_depth = 1.0 / P_ca.z();
    f.depth_ok = true;
  }
}

std::vector<Estimator::Residual> Estimator::build_residuals(bool only_touching_oldest) {
  std::vector<Residual> out;
  const auto add = [&](ceres::CostFunction* c, const ceres::LossFunction* loss, std::vector<double*> blocks) {
    Residual r;
    r.cost.reset(c);
    r.loss = loss;
    r.blocks = std::move(blocks);
    out.push_back(std::move(r));
  };
  const std::size_t n_frames = only_touching_oldest ? std::min<std::size_t>(2, frames_.size()) : frames_.size();
  for (std::size_t i = 1; i < n_frames; ++i) {
    Frame& a = *frames_[i - 1];
    Frame& b = *frames_[i];
    if (b.pre && b.pre->dt_s() > 0.0) add(make_imu_factor(b.pre.get()), nullptr, {a.pose, a.sb, b.pose, b.sb});
    if (options_.encoder_mode != 2 && options_.encoder_increment_fraction > 0.0 && b.enc_span_s > 0.0 &&
        b.enc_weight > 1e-3) {
      const double d = b.enc_dp.norm() * options_.encoder_increment_fraction;
      const double sigma = std::sqrt(options_.encoder_increment_sigma_m * options_.encoder_increment_sigma_m + d * d);
      add(make_encoder_increment_factor(b.enc_dp, Eigen::Vector3d::Constant(sigma), b.enc_weight),
          increment_loss_.get(), {a.pose, b.pose});
    }
  }
  const std::size_t n_enc = only_touching_oldest ? std::min<std::size_t>(1, frames_.size()) : frames_.size();
  for (std::size_t i = 0; i < n_enc; ++i) {
    Frame& f = *frames_[i];
    if (options_.encoder_mode != 2 && f.encoder.valid) {
      const double w = wheel_weight(f.encoder);
      if (w > 1e-3) {
        add(make_encoder_velocity_factor(f.encoder.v_imu_mps, options_.encoder_sigma_mps, w), nullptr, {f.pose, f.sb});
        if (options_.wheel_turn_rate_density > 0.0 && f.turn_span_s > 0.0) {
          add(make_wheel_turn_rate_factor(f.gyro_turn / f.turn_span_s, f.wheel_turn / f.turn_span_s,
                                          options_.body_up_imu,
                                          options_.wheel_turn_rate_density / std::sqrt(f.turn_span_s), f.turn_weight),
              nullptr, {f.sb});
        }
      }
    } else if (f.still) {
      // Zero-velocity constraint while the IMU and the image say the vehicle stands still.
      add(make_encoder_velocity_factor(Eigen::Vector3d::Zero(), Eigen::Vector3d::Constant(0.01), 1.0), nullptr,
          {f.pose, f.sb});
    }
  }
  if (bias_prior_sigma_radps_ > 0.0 && frames_.front()->id == bias_prior_frame_id_) {
    add(make_gyro_bias_prior_factor(init_bg_, bias_prior_sigma_radps_), nullptr, {frames_.front()->sb});
  }
  if (accel_prior_sigma_mps2_ > 0.0 && frames_.front()->id == bias_prior_frame_id_) {
    add(make_accel_bias_prior_factor(init_ba_, accel_prior_sigma_mps2_), nullptr, {frames_.front()->sb});
  }
  const double sqrt_info = options_.focal_px / options_.pixel_sigma_px;
  for (auto& [id, f] : features_) {
    if (!f.in_problem()) continue;
    const int a = index_of(f.anchor_id);
    if (a < 0) continue;
    if (only_touching_oldest && a != 0) continue;
    for (std::size_t k = 1; k < f.obs.size(); ++k) {
      const int j = index_of(f.obs[k].first);
      if (j < 0) continue;
      add(make_reprojection_factor(f.anchor_xy, f.obs[k].second, options_.T_imu_camera, sqrt_info), huber_.get(),
          {frames_[a]->pose, frames_[j]->pose, &f.inv_depth});
    }
  }
  if (prior_) {
    bool touches = !only_touching_oldest;
    for (double* b : prior_->blocks) touches |= (b == frames_[0]->pose || b == frames_[0]->sb);
    if (touches) {
      Residual r;
      r.cost = std::make_unique<PriorFactor>(prior_);
      r.blocks = prior_->blocks;
      out.push_back(std::move(r));
    }
  }
  return out;
}

double Estimator::solve() {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<Residual> residuals = build_residuals(false);
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  for (auto& f : frames_) {
    problem.AddParameterBlock(f->pose, kPoseSize, const_cast<PoseManifold*>(&kPoseManifold));
    problem.AddParameterBlock(f->sb, kSpeedBiasSize);
  }
  for (auto& r : residuals) {
    problem.AddResidualBlock(r.cost.get(), const_cast<ceres::LossFunction*>(r.loss), r.blocks);
  }
  if (!prior_) problem.SetParameterBlockConstant(frames_.front()->pose);
  // Keep a copy to fall back to.
  std::vector<std::vector<double>> saved;
  for (auto& f : frames_) {
    saved.emplace_back(f->pose, f->pose + kPoseSize);
    saved.back().insert(saved.back().end(), f->sb, f->sb + kSpeedBiasSize);
  }
  std::map<std::uint64_t, double> saved_depth;
  for (auto& [id, f] : features_) saved_depth[id] = f.inv_depth;

  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_SCHUR;
  so.trust_region_strategy_type = ceres::DOGLEG;
  so.max_num_iterations = options_.max_iterations;
  so.max_solver_time_in_seconds = options_.max_solve_s;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);

  bool ok = summary.termination_type != ceres::FAILURE;
  for (auto& f : frames_) ok = ok && finite(f->pose, kPoseSize) && finite(f->sb, kSpeedBiasSize);
  if (!ok) {
    for (std::size_t i = 0; i < frames_.size(); ++i) {
      std::copy(saved[i].begin(), saved[i].begin() + kPoseSize, frames_[i]->pose);
      std::copy(saved[i].begin() + kPoseSize, saved[i].end(), frames_[i]->sb);
    }
    for (auto& [id, f] : features_) f.inv_depth = saved_depth[id];
    frames_.back()->issues |= kIssueOptimizerFailed;
  }
  for (auto& f : frames_) {
    Eigen::Map<Eigen::Quaterniond> q(f->pose + 3);
    q.normalize();
  }
  if (ok && prior_ && options_.hold_gauge) hold_gauge(saved.front());
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

void Estimator::hold_gauge(const std::vector<double>& oldest_before) {
  // Heading and position about gravity are unobservable: after a solve the window is turned
  // about the vertical and shifted back so that its oldest frame has the heading and position
  // it had before (the features ride along: they are anchored in the frames).
  const Eigen::Vector3d p_before(oldest_before.data());
  const Eigen::Quaterniond q_before(oldest_before[6], oldest_before[3], oldest_before[4], oldest_before[5]);
  const Eigen::Vector3d p_after(frames_.front()->pose);
  const Eigen::Map<const Eigen::Quaterniond> q_after(frames_.front()->pose + 3);
  const Eigen::Vector3d x_before = q_before * Eigen::Vector3d::UnitX(), x_after = q_after * Eigen::Vector3d::UnitX();
  // The turn about z from the after-heading to the before-heading (horizontal projections).
  const double turn = std::atan2(x_after.x() * x_before.y() - x_after.y() * x_before.x(),
                                 x_after.x() * x_before.x() + x_after.y() * x_before.y());
  const Eigen::Quaterniond Rz(Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitZ()));
  for (auto& f : frames_) {
    Eigen::Map<Eigen::Vector3d> p(f->pose), v(f->sb);
    Eigen::Map<Eigen::Quaterniond> q(f->pose + 3);
    p = Rz * (p - p_after) + p_before;
    q = (Rz * q).normalized();
    v = Rz * v;
  }
}

void Estimator::remove_outliers() {
  for (auto it = features_.begin(); it != features_.end();) {
    Feature& f = it->second;
    bool bad = false;
    if (f.in_problem()) {
      if (!(f.inv_depth > 1.0 / options_.max_depth_m) || !(f.inv_depth < 1.0 / options_.min_depth_m)) {
        bad = true;
      } else {
        const Eigen::Vector3d P_w = point_world(f);
        for (std::size_t k = 1; k < f.obs.size() && !bad; ++k) {
          const int j = index_of(f.obs[k].first);
          const Eigen::Vector3d P_c = (frames_[j]->T_world_imu() * options_.T_imu_camera).inverse() * P_w;
          if (P_c.z() <= 0.0) {
            bad = true;
            break;
          }
          const double err = (P_c.head<2>() / P_c.z() - f.obs[k].second).norm() * options_.focal_px;
          bad = err > options_.max_reprojection_px;
        }
      }
    }
    if (bad) it = features_.erase(it);
    else ++it;
  }
}

void Estimator::repropagate_if_needed() {
  for (std::size_t i = 1; i < frames_.size(); ++i) {
    ImuPreintegration* pre = frames_[i]->pre.get();
    if (!pre) continue;
    const Frame& a = *frames_[i - 1];
    if ((a.bg() - pre->gyro_bias_radps()).norm() > 0.005 || (a.ba() - pre->accel_bias_mps2()).norm() > 0.05) {
      pre->repropagate(a.bg(), a.ba());
    }
  }
}

void Estimator::remove_frame_observations(int frame_id) {
  for (auto it = features_.begin(); it != features_.end();) {
    Feature& f = it->second;
    const auto o = std::find_if(f.obs.begin(), f.obs.end(), [&](const auto& p) { return p.first == frame_id; });
    if (o == f.obs.end()) {
      ++it;
      continue;
    }
    if (f.anchor_id == frame_id && f.obs.size() >= 2) {
      // Move the anchor to the next observing frame, carrying the depth over.
      const auto& nb = f.obs[o == f.obs.begin() ? 1 : 0];
      if (f.depth_ok) {
        const Eigen::Vector3d P_w = point_world(f);
        const int b = index_of(nb.first);
        const Eigen::Vector3d P_c = (frames_[b]->T_world_imu() * options_.T_imu_camera).inverse() * P_w;
        if (P_c.z() > options_.min_depth_m && P_c.z() < options_.max_depth_m) {
          f.inv_depth = 1.0 / P_c.z();
        } else {
          f.depth_ok = false;
        }
      }
      f.anchor_id = nb.first;
      f.anchor_xy = nb.second;
    }
    f.obs.erase(o);
    if (f.obs.empty()) it = features_.erase(it);
    else ++it;
  }
}

void Estimator::marginalize_oldest() {
  Frame& old = *frames_.front();
  std::vector<Residual> residuals = build_residuals(true);
  std::vector<double*> drop{old.pose, old.sb};
  for (auto& [id, f] : features_) {
    if (f.in_problem() && f.anchor_id == old.id) drop.push_back(&f.inv_depth);
  }
  if (!prior_) {
    // The first marginalization: the oldest pose was held constant (the gauge); a stiff prior on
    // it carries the gauge into the new prior, so later solves stay anchored.
    auto anchor = std::make_shared<PriorInfo>();
    anchor->blocks = {old.pose};
    anchor->ambient_sizes = {kPoseSize};
    anchor->tangent_sizes = {kPoseTangent};
    anchor->is_pose = {true};
    anchor->x0 = {std::vector<double>(old.pose, old.pose + kPoseSize)};
    anchor->J = Eigen::MatrixXd::Identity(kPoseTangent, kPoseTangent) * 1e3;
    anchor->r0 = Eigen::VectorXd::Zero(kPoseTangent);
    Residual r;
    r.cost = std::make_unique<PriorFactor>(anchor);
    r.blocks = anchor->blocks;
    residuals.push_back(std::move(r));
  }
  std::vector<ResidualBlock> views;
  for (const auto& r : residuals) views.push_back({r.cost.get(), r.loss, r.blocks});
  std::set<double*> poses;
  for (auto& f : frames_) poses.insert(f->pose);
  prior_ = marginalize(views, drop, [&](double* b) -> const ceres::Manifold* {
    return poses.count(b) ? &kPoseManifold : nullptr;
  });
  if (options_.restart_marginalized_tracks) {
    // Their observations in the window are in the prior now: a track that went on from the next
    // frame would count them again in the next prior (and in every later one). It restarts at
    // its next new observation instead.
    for (auto it = features_.begin(); it != features_.end();) {
      if (it->second.in_problem() && it->second.anchor_id == old.id) it = features_.erase(it);
      else ++it;
    }
  }
  // The other features anchored in the oldest frame (no depth yet: not in the prior) move to
  // their next frame.
  remove_frame_observations(old.id);
  frames_.pop_front();
  frames_.front()->pre.reset();
  frames_.front()->enc_span_s = 0.0;  // its increment was from the frame just removed
}

void Estimator::drop_second_newest() {
  const std::size_t s_idx = frames_.size() - 2;
  Frame& s = *frames_[s_idx];
  Frame& newest = *frames_.back();
  if (prior_) {
    bool in_prior = false;
    for (double* b : prior_->blocks) in_prior |= (b == s.pose || b == s.sb);
    if (in_prior) {
      Residual r;
      r.cost = std::make_unique<PriorFactor>(prior_);
      r.blocks = prior_->blocks;
      std::set<double*> poses;
      for (auto& f : frames_) poses.insert(f->pose);
      prior_ = marginalize({{r.cost.get(), nullptr, r.blocks}}, {s.pose, s.sb},
                           [&](double* b) -> const ceres::Manifold* { return poses.count(b) ? &kPoseManifold : nullptr; });
    }
  }
  if (s.turn_span_s > 0.0 && newest.turn_span_s > 0.0) {
    newest.gyro_turn += s.gyro_turn;
    newest.wheel_turn += s.wheel_turn;
    newest.turn_span_s += s.turn_span_s;
    newest.turn_weight = std::min(newest.turn_weight, s.turn_weight);
  }
  if (s.enc_span_s > 0.0 && newest.enc_span_s > 0.0) {
    newest.enc_dp = s.enc_dp + s.enc_dR * newest.enc_dp;
    newest.enc_dR = s.enc_dR * newest.enc_dR;
    newest.enc_span_s += s.enc_span_s;
    newest.enc_weight = std::min(newest.enc_weight, s.enc_weight);
  } else {
    newest.enc_span_s = 0.0;  // a part without wheels: no increment over the merged interval
  }
  if (s.pre && newest.pre) {
    auto merged = std::make_unique<ImuPreintegration>(*s.pre);
    merged->append(*newest.pre);
    newest.pre = std::move(merged);
  }
  remove_frame_observations(s.id);
  frames_.erase(frames_.begin() + static_cast<std::ptrdiff_t>(s_idx));
}

WindowState Estimator::snapshot(const Frame& f) const {
  WindowState s;
  s.t = f.t;
  s.R_world_imu = f.R();
  s.p_world_imu = f.p();
  s.v_world_mps = f.v();
  s.gyro_bias_radps = f.bg();
  s.accel_bias_mps2 = f.ba();
  s.keyframe = f.keyframe;
  s.tracked = static_cast<int>(f.px.size());
  s.issues = f.issues;
  int n = 0;
  for (const auto& [id, feat] : features_) n += feat.in_problem() ? 1 : 0;
  s.features_in_window = n;
  // Without tracks the window still has the IMU and, if usable, the wheels: that is tracking
  // (the paper's point on sparse scenes). IMU alone is a prediction: kLost.
  const bool wheels_used = options_.encoder_mode != 2 && f.encoder.valid &&
                           (options_.encoder_mode == 1 || f.encoder.phi >= 0.5);
  s.state = s.tracked >= 8 || wheels_used ? TrackingState::kTracking : TrackingState::kLost;
  return s;
}

WindowState Estimator::process(const FramePacket& packet) {
  const double cpu0 = thread_cpu_ms();
  const auto wall0 = std::chrono::steady_clock::now();
  if (!huber_) {
    huber_ = std::make_unique<ceres::HuberLoss>(options_.huber_px / options_.pixel_sigma_px);
    if (options_.encoder_increment_huber > 0.0) {
      increment_loss_ = std::make_unique<ceres::HuberLoss>(options_.encoder_increment_huber);
    }
  }
  if (!initialized_) {
    WindowState s = try_initialize(packet);
    if (!initialized_) {
      previous_features_ = packet.features;
      last_ = s;
      return s;
    }
  } else {
    add_frame(packet, false);
  }
  triangulate();
  solve();
  remove_outliers();
  WindowState out = snapshot(*frames_.back());
  repropagate_if_needed();
  if (frames_.size() >= 3 && !frames_[frames_.size() - 2]->keyframe) {
    drop_second_newest();
  } else if (static_cast<int>(frames_.size()) > options_.window_keyframes + 1) {
    marginalize_oldest();
  }
  previous_features_ = packet.features;
  out.solve_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - wall0).count();
  out.solve_cpu_ms = thread_cpu_ms() - cpu0;
  last_ = out;
  return out;
}

}  // namespace slam::vio::internal
