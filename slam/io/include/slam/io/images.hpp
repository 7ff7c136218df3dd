#pragma once
/// @file
/// Image files <-> api::Image (OpenCV stays inside slam_io). Colour images come back in OpenCV's
/// channel order, api::PixelFormat::kBgr8, and grayscale ones as kMono8; depth images are
/// 16-bit single-channel PNGs (TUM: value / 5000 = metres).

#include <filesystem>

#include "api/samples.hpp"

namespace slam::io {

/// Reads an 8-bit colour or grayscale image (PNG, JPG, whatever OpenCV decodes): 3 channels ->
/// kBgr8, 1 channel -> kMono8. Throws DatasetError naming the file when it is missing, cannot be
/// decoded or has another type (the message names the type found, e.g. CV_16UC1).
api::Image read_color_image(const std::filesystem::path& path);

/// Reads a depth PNG, which must be 16-bit single channel (CV_16UC1), as kDepthU16 with the given
/// depth_scale (units per metre; TUM 5000). Throws DatasetError naming the file and the type found
/// for anything else (an 8-bit PNG, a colour PNG...).
api::Image read_depth_png(const std::filesystem::path& path, double depth_scale = 5000.0);

/// Writes a kBgr8, kRgb8 (stored as a normal colour PNG) or kMono8 image as PNG. Throws
/// DatasetError for another format, an inconsistent buffer or a failed write.
void write_color_png(const std::filesystem::path& path, const api::Image& image);

/// Writes a depth image as a 16-bit PNG in units of 1/depth_scale m. kDepthU16 is written as is
/// and its depth_scale must equal `depth_scale`; kDepthF32 (metres) is rounded to the nearest unit,
/// with NaN, values <= 0 and values beyond 65535 units written as 0 (no depth).
void write_depth_png(const std::filesystem::path& path, const api::Image& image,
                     double depth_scale = 5000.0);

}  // namespace slam::io
