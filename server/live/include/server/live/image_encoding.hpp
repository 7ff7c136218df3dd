#pragma once
/// @file
/// sensor_msgs/Image -> api::Image: the encodings robotd takes (color "rgb8", "bgr8", "mono8";
/// depth "16UC1" in millimetres and "32FC1" in metres, as the RealSense driver publishes them,
/// plus "mono16" as an alias of 16UC1) with the size checks, copying the pixels once (rows packed
/// when the message's step has padding). No DDS types here, so it is tested without Cyclone.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>

#include "api/samples.hpp"
#include "server/live/health.hpp"

namespace server::live {

/// The fields of a sensor_msgs/Image the conversion reads; `data` is not owned.
struct RawImage {
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  std::string_view encoding;
  bool big_endian = false;
  std::uint32_t step = 0;  ///< bytes per row in `data`
  const std::uint8_t* data = nullptr;
  std::size_t size = 0;  ///< bytes in `data`
};

/// Which stream an image is for: the encodings each takes differ.
enum class ImageRole : std::uint8_t { kColor, kDepth };

struct ConvertedImage {
  std::optional<api::Image> image;  ///< set on success
  Reason reason = Reason::kEncoding;  ///< when not
};

/// Converts with one copy. Rejects (kEncoding) an encoding the role does not take or big-endian
/// multi-byte data; (kSize) a zero size, a step smaller than a row, data shorter than step *
/// height, more than 8192 x 8192 pixels.
ConvertedImage convert_image(const RawImage& raw, ImageRole role);

/// Bytes that convert_image copies for an image (width * height * bytes per pixel): the
/// benchmark's "one copy per image" check.
std::size_t copied_bytes(const api::Image& image);

}  // namespace server::live
