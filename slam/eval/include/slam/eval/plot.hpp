#pragma once
/// @file
/// A self-contained SVG picture of an ATE evaluation: ground truth and aligned estimate seen from
/// above (or along another axis), the error of every associated pair as a thin segment, a metre
/// grid, a scale bar, start and end markers and a legend. And the slip plot (the paper's Fig. 8):
/// the encoder-gyro yaw-rate difference and the slip factor over time, true slips shaded.

#include <filesystem>
#include <span>
#include <string>
#include <string_view>

#include "api/samples.hpp"
#include "slam/eval/ate.hpp"
#include "slam/eval/slip.hpp"

namespace slam::eval {

/// The axis-aligned plane a plot projects onto.
enum class PlotPlane {
  kXY,  ///< top-down for a z-up world (the robot's)
  kXZ,
  kYZ,
};

/// "xy", "xz" or "yz".
std::string_view to_string(PlotPlane plane);

/// The axis-aligned plane in which `poses` spread most: the two coordinate axes of largest
/// position variance. kXY when there are no poses.
PlotPlane dominant_plane(std::span<const api::StampedPose> poses);

/// Options of render_trajectory_svg().
struct PlotOptions {
  PlotPlane plane = PlotPlane::kXY;  ///< (default: top-down)
  int width_px = 900;                ///< (default: 900; at least 300)
  int height_px = 700;               ///< (default: 700; at least 250)
  std::string groundtruth_label;     ///< shown in the title, typically the file name
  std::string estimate_label;        ///< shown in the title, typically the file name
};

/// The SVG document (UTF-8 text). `ate` must come from evaluate_ate(gt, est, ...).
std::string render_trajectory_svg(std::span<const api::StampedPose> gt,
                                  std::span<const api::StampedPose> est, const AteResult& ate,
                                  const PlotOptions& options = {});

/// Renders and writes the SVG to `path`. Throws EvalError when it cannot be written.
void write_trajectory_svg(const std::filesystem::path& path, std::span<const api::StampedPose> gt,
                          std::span<const api::StampedPose> est, const AteResult& ate,
                          const PlotOptions& options = {});

/// Options of render_slip_svg().
struct SlipPlotOptions {
  int width_px = 1000;  ///< (default: 1000; at least 400)
  int height_px = 600;  ///< (default: 600; at least 350)
  std::string title;    ///< (default: empty, "slip detection")
  /// Draws +-threshold_radps as dashed lines on the yaw-rate panel (the detector's beta), when
  /// set and > 0 (rad/s).
  double threshold_radps = 0.0;
};

/// The paper's Fig. 8 as an SVG document: two panels over time (s, the stamps of the data),
/// the encoder-minus-gyro yaw-rate difference (rad/s) above and the slip factor phi_k below,
/// with the true slip intervals shaded in both and the detected ones drawn as bars under the
/// phi_k panel. Rows must be sorted by stamp (read_estimates_csv keeps the file's order; rows
/// out of order are drawn as they come). Any of the inputs may be empty.
std::string render_slip_svg(std::span<const EstimateRow> rows, std::span<const api::SlipInterval> truth,
                            std::span<const api::SlipInterval> detected, const SlipPlotOptions& options = {});

/// Renders and writes the slip plot to `path`. Throws EvalError when it cannot be written.
void write_slip_svg(const std::filesystem::path& path, std::span<const EstimateRow> rows,
                    std::span<const api::SlipInterval> truth, std::span<const api::SlipInterval> detected,
                    const SlipPlotOptions& options = {});

}  // namespace slam::eval
