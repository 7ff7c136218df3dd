#include "slam/core/system.hpp"

#include <algorithm>
#include <stdexcept>

namespace slam {

const char* to_string(LoopCorrection::Kind kind) {
  switch (kind) {
    case LoopCorrection::Kind::kLoop: return "loop";
    case LoopCorrection::Kind::kRelocalization: return "relocalization";
    case LoopCorrection::Kind::kMapLocalized: return "map_localized";
  }
  return "unknown";
}

const char* to_string(LoopCorrection::Cue cue) {
  switch (cue) {
    case LoopCorrection::Cue::kOrb: return "orb";
    case LoopCorrection::Cue::kDepth: return "depth";
    case LoopCorrection::Cue::kFloor: return "floor";
  }
  return "unknown";
}

Eigen::Isometry3d apply_loop_correction(const LoopCorrection& correction, api::Time t,
                                        const Eigen::Isometry3d& T_world_x, const Eigen::Isometry3d& T_world_odom_then) {
  const auto& kfs = correction.keyframes;
  const Eigen::Isometry3d* now = &correction.T_world_odom;
  if (!kfs.empty()) {
    // The last keyframe at or before t (the first one for poses before it).
    auto it = std::upper_bound(kfs.begin(), kfs.end(), t,
                               [](api::Time a, const std::pair<api::Time, Eigen::Isometry3d>& k) { return a < k.first; });
    now = it == kfs.begin() ? &kfs.front().second : &std::prev(it)->second;
  }
  return *now * T_world_odom_then.inverse() * T_world_x;
}

void System::save_map(const std::string&) const {
  throw std::runtime_error("the " + name() + " pipeline has no map to save (loop closure off or not supported)");
}

const char* to_string(TrackingState state) {
  switch (state) {
    case TrackingState::kNotInitialized: return "not_initialized";
    case TrackingState::kInitializing: return "initializing";
    case TrackingState::kTracking: return "tracking";
    case TrackingState::kLost: return "lost";
  }
  return "unknown";
}

std::string issues_to_string(std::uint32_t issues) {
  static constexpr std::pair<std::uint32_t, const char*> kNames[] = {
      {kIssueNoDepth, "no_depth"},           {kIssueBlackImage, "black_image"},
      {kIssueBadTimestamp, "bad_timestamp"}, {kIssueSizeMismatch, "size_mismatch"},
      {kIssueFewFeatures, "few_features"},   {kIssueImuGap, "imu_gap"},
      {kIssueEncoderJump, "encoder_jump"},   {kIssueInitFailed, "init_failed"},
      {kIssueOptimizerFailed, "optimizer_failed"}, {kIssueWheelAided, "wheel_aided"},
      {kIssueInitBiasPrior, "init_bias_prior"},
  };
  std::string out;
  for (const auto& [bit, name] : kNames) {
    if (issues & bit) {
      if (!out.empty()) out += ',';
      out += name;
    }
  }
  return out;
}

}  // namespace slam
