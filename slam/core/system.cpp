#include "slam/core/system.hpp"

namespace slam {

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
