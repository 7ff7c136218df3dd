#include "server/live/image_encoding.hpp"

#include <cstring>
#include <memory>
#include <vector>

namespace server::live {

namespace {

struct Encoding {
  std::string_view name;
  api::PixelFormat format;
  bool color;
  double depth_scale;  // units per metre for 16-bit depth
};

constexpr Encoding kEncodings[] = {
    {"rgb8", api::PixelFormat::kRgb8, true, 0.0},
    {"bgr8", api::PixelFormat::kBgr8, true, 0.0},
    {"mono8", api::PixelFormat::kMono8, true, 0.0},
    {"16UC1", api::PixelFormat::kDepthU16, false, 1000.0},  // REP 118: millimetres
    {"mono16", api::PixelFormat::kDepthU16, false, 1000.0},
    {"32FC1", api::PixelFormat::kDepthF32, false, 0.0},     // REP 118: metres
};

constexpr std::uint32_t kMaxSide = 8192;

}  // namespace

ConvertedImage convert_image(const RawImage& raw, ImageRole role) {
  const Encoding* enc = nullptr;
  for (const Encoding& e : kEncodings)
    if (e.name == raw.encoding) enc = &e;
  if (!enc || enc->color != (role == ImageRole::kColor)) return {std::nullopt, Reason::kEncoding};
  const int bpp = api::bytes_per_pixel(enc->format);
  // Multi-byte pixels in the other byte order would need a swap (and a second pass): rejected.
  if (raw.big_endian && bpp > 1 && enc->format != api::PixelFormat::kRgb8 && enc->format != api::PixelFormat::kBgr8)
    return {std::nullopt, Reason::kEncoding};
  if (raw.width == 0 || raw.height == 0 || raw.width > kMaxSide || raw.height > kMaxSide || !raw.data)
    return {std::nullopt, Reason::kSize};
  const std::size_t row = static_cast<std::size_t>(raw.width) * static_cast<std::size_t>(bpp);
  if (raw.step < row || raw.size < static_cast<std::size_t>(raw.step) * raw.height) return {std::nullopt, Reason::kSize};

  auto pixels = std::make_shared<std::vector<std::uint8_t>>(row * raw.height);  // the one copy
  if (raw.step == row) {
    std::memcpy(pixels->data(), raw.data, row * raw.height);
  } else {
    for (std::uint32_t r = 0; r < raw.height; ++r)
      std::memcpy(pixels->data() + r * row, raw.data + static_cast<std::size_t>(r) * raw.step, row);
  }
  api::Image img;
  img.width = static_cast<int>(raw.width);
  img.height = static_cast<int>(raw.height);
  img.format = enc->format;
  if (enc->format == api::PixelFormat::kDepthU16) img.depth_scale = enc->depth_scale;
  img.step = row;
  img.data = std::move(pixels);
  return {std::move(img), Reason::kEncoding};
}

std::size_t copied_bytes(const api::Image& image) { return image.data ? image.data->size() : 0; }

}  // namespace server::live
