#pragma once
/// @file
/// server::live::FramePairer: color and depth images of one camera arrive as separate messages
/// (the RealSense driver publishes aligned depth with the color frame's stamp, a plain V4L2
/// camera with its own); a frame is a color image and the depth image nearest in stamp within a
/// tolerance. Not thread-safe (the source serializes calls). Both streams are expected in stamp
/// order (the caller rejects out-of-order stamps first).

#include <cstddef>
#include <deque>
#include <functional>
#include <optional>

#include "api/samples.hpp"

namespace server::live {

struct FramePairerOptions {
  double tolerance_s = 0.015;  ///< |t_color - t_depth| at most (default: 15 ms, half a 30 Hz period)
  std::size_t max_pending = 4;  ///< images of each stream waiting for a partner (default: 4)
  bool with_depth = true;       ///< false: every color image is a frame by itself
};

class FramePairer {
 public:
  /// `on_drop` gets each image that can no longer be paired (counted as kUnpaired by the caller):
  /// true for color, false for depth.
  FramePairer(FramePairerOptions options, std::function<void(bool color)> on_drop);

  /// A color image at `t`; the frame it completes, if any (stamped with the color's stamp).
  std::optional<api::ImageFrame> add_color(api::Time t, api::Image color);
  /// A depth image at `t`; the frame it completes, if any.
  std::optional<api::ImageFrame> add_depth(api::Time t, api::Image depth);

  std::size_t pending_color() const { return color_.size(); }
  std::size_t pending_depth() const { return depth_.size(); }

 private:
  struct Item {
    api::Time t;
    api::Image image;
  };
  std::optional<api::ImageFrame> match(bool color_in);
  const FramePairerOptions options_;
  const std::int64_t tolerance_ns_;
  std::function<void(bool)> on_drop_;
  std::deque<Item> color_, depth_;
};

}  // namespace server::live
