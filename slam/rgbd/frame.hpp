#pragma once
// One camera frame as OMFF-SLAM's tracker sees it, and the builder that extracts its features
// (internal to slam_rgbd).

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <vector>

#include "api/calibration.hpp"
#include "api/samples.hpp"
#include "slam/core/system.hpp"
#include "slam/features/gray_image.hpp"
#include "slam/features/lines.hpp"
#include "slam/features/matching.hpp"
#include "slam/features/orb.hpp"
#include "slam/geometry/camera.hpp"
#include "slam/map/map.hpp"
#include "slam/planes/manhattan.hpp"
#include "slam/planes/plane_extractor.hpp"
#include "slam/rgbd/omff_system.hpp"

namespace slam::rgbd::internal {

/// CPU time of the calling thread (ms): the stage timings use it, so that they measure the
/// tracking work on a machine shared with other processes.
double thread_cpu_ms();

struct Frame {
  api::Time t;
  /// Keypoints in undistorted pixels (the grid and match_by_projection work on these).
  features::OrbFeatures orb;
  features::KeypointGrid grid;
  /// Segments in undistorted pixels with their LBD descriptors.
  features::LineFeatures lines;
  std::vector<planes::Plane> planes;
  std::optional<planes::ManhattanFrame> manhattan;
  /// The map's view of the same features (undistorted, depth, 3D lines, plane information).
  std::shared_ptr<map::FrameFeatures> features;
  bool has_depth = false;
  std::uint32_t issues = kIssueNone;
};

/// Extracts the enabled features of a frame and times each stage.
class FrameBuilder {
 public:
  FrameBuilder(const OmffOptions& options, const api::Calibration& calibration);
  /// Builds the frame; `stages` receives the stage timings ("gray", "orb", "lines", "planes",
  /// "manhattan"). The color image must have the calibration's size (checked by the caller).
  Frame build(const api::ImageFrame& image, std::vector<StageTime>* stages);

  const features::ScalePyramid& pyramid() const { return orb_.pyramid(); }
  const geometry::PinholeCamera& camera() const { return camera_; }

 private:
  double depth_at(const api::Image& depth, int u, int v) const;

  OmffOptions options_;
  api::Calibration calibration_;
  geometry::PinholeCamera camera_;
  features::OrbExtractor orb_;
  features::LineExtractor lines_;
  std::unique_ptr<planes::PlaneExtractor> planes_;
  features::GrayImage gray_;
};

}  // namespace slam::rgbd::internal
