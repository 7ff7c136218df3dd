#pragma once
/// @file
/// The visual front end of the IMS-VSLAM pipeline (paper section 3.2): Harris corners kept at a
/// minimum spacing and evenly spread over the image (the selection of cv::goodFeaturesToTrack
/// with useHarrisDetector, plus an absolute response floor and a grid quota), tracked between consecutive frames by
/// pyramidal Lucas-Kanade optical flow with a forward-backward check, a border check and RANSAC
/// on the fundamental matrix (on undistorted points). Feature ids are stable across frames and
/// never reused. Depth, when the frame has it, is sampled per track; the tracker works from the
/// color image alone. OpenCV stays inside the .cpp.

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "api/calibration.hpp"
#include "api/samples.hpp"

namespace slam::klt {

struct TrackerOptions {
  /// Tracks kept per frame; new corners refill up to this number. (default: 150)
  int max_features = 150;
  /// Minimum distance between two tracks, new corners are masked around existing ones (px).
  /// (default: 30)
  double min_distance_px = 30.0;
  /// New corners are detected only once fewer than refill_ratio * max_features tracks remain
  /// (1: in every frame that lost any; lower values detect less often, in larger batches).
  /// (default: 0.9)
  double refill_ratio = 0.9;
  /// Corners are spread over a grid_cols x grid_rows grid: each cell gets an equal share of the
  /// refill before the strongest corners anywhere fill the rest. (default: 4 x 3)
  int grid_cols = 4;
  int grid_rows = 3;
  /// The weakest corner kept, relative to the strongest Harris response outside the existing
  /// tracks' neighbourhoods (as cv::goodFeaturesToTrack's qualityLevel). The response grows with
  /// contrast^4, so this is far below the 0.01 usual for Shi-Tomasi: at 0.001 a first EuRoC frame
  /// (a calibration board at 0.02) gave 52 corners where 135 were there. (default: 1e-4)
  double harris_quality = 1e-4;
  /// Absolute floor on the Harris response (cv::cornerHarris of the 8-bit gray image, block
  /// harris_block_size, Sobel 3): camera noise of sigma 1.5 gray levels alone reaches ~1.5e-8,
  /// so corners below this are noise, which KLT cannot follow. (default: 5e-7, ~2.4x the noise
  /// contrast)
  double min_harris_response = 5e-7;
  double harris_k = 0.04;     ///< Harris detector free parameter (default: 0.04)
  int harris_block_size = 3;  ///< Harris neighbourhood (px) (default: 3)
  /// A corner must also be one at the scale of the flow window: the smaller over the larger
  /// eigenvalue of the gradient structure tensor over the klt_window_px window must reach this.
  /// The stair steps of a sloped, aliased edge are Harris corners at 3 px but an edge over the
  /// window, along which the flow slides (aperture problem: 12 px median off the true motion on
  /// in_sp_quad). 0.05 removed those and cost od_cuboid 48 -> 30 tracks per frame, 0.1 cost
  /// 48 -> 22, 0.02 kept the sliding ones. 0: off. (default: 0.05)
  double min_window_eigen_ratio = 0.05;
  /// Images whose gray-level standard deviation is below this carry no texture: no corners are
  /// detected (a black or uniform frame) (gray levels). (default: 2)
  double min_texture_stddev = 2.0;
  /// Lucas-Kanade window side (px, odd); 15 was as accurate as 21 on the simulator's frames
  /// (0.054 vs 0.060 px median against the true motion) at half the flow time. (default: 15)
  int klt_window_px = 15;
  /// Pyramid levels above the full image (cv maxLevel). (default: 3)
  int klt_pyramid_levels = 3;
  int klt_max_iterations = 30;   ///< per level (default: 30)
  double klt_epsilon_px = 0.01;  ///< iteration stop (px) (default: 0.01)
  /// Forward-backward check: a track whose backward flow lands further than this from where it
  /// started is dropped (px). (default: 0.5)
  double max_fb_error_px = 0.5;
  /// Tracks closer than this to the image border are dropped, and corners are not detected
  /// there: a flow window reaching outside the image loses accuracy (0.1-0.3 px at 8 px from
  /// the border with a 21 px window) (px). (default: 12)
  double border_px = 12.0;
  /// RANSAC on the fundamental matrix between the undistorted points of the two frames.
  /// (default: true)
  bool ransac = true;
  /// RANSAC inlier threshold: distance to the epipolar line in undistorted pixels (px).
  /// (default: 1.0)
  double ransac_threshold_px = 1.0;
  double ransac_confidence = 0.999;  ///< (default: 0.999)
  /// RANSAC runs only with at least this many tracks (default: 12)
  int ransac_min_tracks = 12;
  /// Depth sampling: a 3x3 neighbourhood whose valid depths spread more than
  /// depth_edge_ratio * median is a depth edge and gives no depth. (default: 0.05)
  double depth_edge_ratio = 0.05;
  /// With depth, a new corner whose (2 r + 1)^2 neighbourhood holds valid depths that spread
  /// more than occlusion_ratio * the nearest one is not taken: it is likely an occlusion corner
  /// (a near edge over a far background), whose image motion is that of no 3D point. 0: off.
  /// (default: r = 4 px, ratio 0.1)
  int occlusion_radius_px = 4;
  double occlusion_ratio = 0.1;
  double min_depth_m = 0.1;   ///< depths outside [min, max] are invalid (m) (default: 0.1)
  double max_depth_m = 10.0;  ///< (default: 10)
};

/// Why a frame gave fewer tracks than asked, if anything.
enum class FrameStatus : std::uint8_t {
  kOk,
  kTextureless,   ///< the image has no texture: every track lost, nothing detected
  kBadImage,      ///< empty color image or an unsupported pixel format: frame skipped
  kSizeMismatch,  ///< the color size differs from the intrinsics': frame skipped
};
const char* to_string(FrameStatus status);

/// One tracked feature in the current frame.
struct Track {
  std::uint64_t id = 0;  ///< stable across frames, never reused (starts at 1)
  Eigen::Vector2d uv_px = Eigen::Vector2d::Zero();  ///< pixel position (distorted image, px)
  /// Undistorted normalized image coordinates (x/z, y/z) through the intrinsics' plumb bob.
  Eigen::Vector2d xy_normalized = Eigen::Vector2d::Zero();
  /// Frames this feature has been tracked through before this one (0: detected in this frame).
  int age = 0;
  /// Depth (z along the optical axis, m) sampled from the frame's depth image; NaN when the
  /// frame has none or the pixel has no valid depth or sits on a depth edge.
  double depth_m = std::numeric_limits<double>::quiet_NaN();
};

/// Per-frame counters and times.
struct TrackerStats {
  FrameStatus status = FrameStatus::kOk;
  int previous = 0;          ///< tracks of the previous frame
  int tracked = 0;           ///< of those, tracks that survived every check into this frame
  int lost_flow = 0;         ///< optical flow did not converge
  int rejected_fb = 0;       ///< dropped by the forward-backward check
  int rejected_border = 0;   ///< dropped for leaving the image (border_px)
  int rejected_ransac = 0;   ///< dropped as fundamental-matrix outliers
  bool ransac_ran = false;   ///< RANSAC was run (enough tracks and it found a model)
  int detected = 0;          ///< new corners added in this frame
  int rejected_occlusion = 0;  ///< corners not taken as occlusion corners (depth only)
  int rejected_edge = 0;       ///< corners not taken as edges at the window scale
  int with_depth = 0;        ///< tracks with a valid depth
  /// The frame's depth image was not used (another size than color, or an unsupported format);
  /// every depth is NaN.
  bool depth_ignored = false;
  double pyramid_ms = 0.0;   ///< gray conversion and pyramid
  double flow_ms = 0.0;      ///< forward and backward optical flow
  double ransac_ms = 0.0;
  double detect_ms = 0.0;
  double total_ms = 0.0;     ///< the whole track() call
};

/// The tracker's output for one frame.
struct TrackedFrame {
  api::Time t;
  std::vector<Track> tracks;
  TrackerStats stats;
};

/// Tracks features through consecutive frames (call track() in time order). Not thread-safe;
/// one instance per camera. Copy deleted.
class Tracker {
 public:
  /// Throws std::invalid_argument for bad intrinsics or options (max_features < 1, an even or
  /// too small window, non-positive thresholds).
  explicit Tracker(const api::CameraIntrinsics& intrinsics, const TrackerOptions& options = {});
  ~Tracker();
  Tracker(const Tracker&) = delete;
  Tracker& operator=(const Tracker&) = delete;
  Tracker(Tracker&&) noexcept;
  Tracker& operator=(Tracker&&) noexcept;

  /// Tracks the previous frame's features into `frame` and refills. Color: kBgr8, kRgb8 or
  /// kMono8; depth (optional, registered to color, same size): kDepthU16 (with its depth_scale)
  /// or kDepthF32, else ignored (stats.depth_ignored). Never throws on bad images: they are
  /// reported in stats.status, and a skipped frame (kBadImage, kSizeMismatch) returns no tracks
  /// and leaves the tracker's state as it was.
  TrackedFrame track(const api::ImageFrame& frame);
  /// Forgets every track (ids keep increasing).
  void reset();
  const TrackerOptions& options() const;

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

/// Depth (m) at pixel uv from a kDepthU16 or kDepthF32 image: the median of the valid depths of
/// the 3x3 neighbourhood of the nearest pixel, NaN when there is none, when uv is outside the
/// image or when the neighbourhood spans a depth edge (spread > edge_ratio * median).
double sample_depth_m(const api::Image& depth, const Eigen::Vector2d& uv_px,
                      double edge_ratio = 0.05, double min_depth_m = 0.1,
                      double max_depth_m = 10.0);

}  // namespace slam::klt
