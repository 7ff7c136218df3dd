#include "sim/render/texture.hpp"

#include <stdexcept>
#include <string>

namespace sim::render {
namespace {

bool is_power_of_two(int v) { return v > 0 && (v & (v - 1)) == 0; }

int log2_int(int v) {
  int l = 0;
  while ((1 << l) < v) ++l;
  return l;
}

std::uint32_t pack(unsigned r, unsigned g, unsigned b) { return r | (g << 8) | (b << 16); }

}  // namespace

Texture::Texture(int width, int height, const std::vector<std::uint8_t>& rgb) {
  if (!is_power_of_two(width) || !is_power_of_two(height) || width > 4096 || height > 4096) {
    throw std::invalid_argument("texture: size must be powers of two up to 4096, got " +
                                std::to_string(width) + " x " + std::to_string(height));
  }
  if (rgb.size() != static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 3) {
    throw std::invalid_argument("texture: expected " + std::to_string(width * height * 3) +
                                " bytes, got " + std::to_string(rgb.size()));
  }
  // Level sizes: halve each side until 1 x 1 (a side at 1 stays 1).
  std::size_t total = 0;
  for (int w = width, h = height, level = 0;; ++level) {
    Level l;
    l.width = w;
    l.height = h;
    l.width_log2 = log2_int(w);
    l.width_mask = w - 1;
    l.height_mask = h - 1;
    l.scale = 1.0f / static_cast<float>(1 << level);
    l.offset = total;
    total += static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
    levels_.push_back(l);
    if (w == 1 && h == 1) break;
    w = w > 1 ? w / 2 : 1;
    h = h > 1 ? h / 2 : 1;
  }
  texels_.resize(total);
  for (std::size_t i = 0; i < static_cast<std::size_t>(width) * height; ++i) {
    texels_[i] = pack(rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]);
  }
  // Box-filter each level from the one above (integer, rounded).
  for (std::size_t li = 1; li < levels_.size(); ++li) {
    const Level& src = levels_[li - 1];
    const Level& dst = levels_[li];
    const int fx = src.width / dst.width;   // 1 or 2
    const int fy = src.height / dst.height; // 1 or 2
    for (int y = 0; y < dst.height; ++y) {
      for (int x = 0; x < dst.width; ++x) {
        unsigned sum[3] = {0, 0, 0};
        for (int dy = 0; dy < fy; ++dy) {
          for (int dx = 0; dx < fx; ++dx) {
            const std::uint32_t c = texels_[src.offset + static_cast<std::size_t>(y * fy + dy) *
                                                             src.width + (x * fx + dx)];
            sum[0] += c & 0xFFu;
            sum[1] += (c >> 8) & 0xFFu;
            sum[2] += (c >> 16) & 0xFFu;
          }
        }
        const unsigned n = static_cast<unsigned>(fx * fy);
        texels_[dst.offset + static_cast<std::size_t>(y) * dst.width + x] =
            pack((sum[0] + n / 2) / n, (sum[1] + n / 2) / n, (sum[2] + n / 2) / n);
      }
    }
  }
}

Eigen::Vector3f Texture::mean_rgb() const {
  const std::uint32_t c = texels_[levels_.back().offset];
  return {static_cast<float>(c & 0xFFu), static_cast<float>((c >> 8) & 0xFFu),
          static_cast<float>((c >> 16) & 0xFFu)};
}

}  // namespace sim::render
