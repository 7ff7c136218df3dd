#pragma once
/// @file
/// Procedural textures: small RGB images with a mip pyramid, generated deterministically from a
/// seed, sampled with wrap-around and bilinear filtering at a per-pixel mip level.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

namespace sim::render {

/// An RGB colour, 8 bits per channel.
using Rgb = std::array<std::uint8_t, 3>;

/// An RGB texture with its mip pyramid. Width and height are powers of two (1..4096); the texture
/// repeats in both directions. Texel coordinates (s, t) are in level-0 texels: column s, row t,
/// row 0 at the top of the image; texel (i, j) covers [i, i+1) x [j, j+1).
class Texture {
 public:
  /// From row-major RGB8 pixels (3 bytes per texel). Throws std::invalid_argument when a size is
  /// not a power of two or the buffer size does not match.
  Texture(int width, int height, const std::vector<std::uint8_t>& rgb);

  int width() const { return levels_[0].width; }
  int height() const { return levels_[0].height; }
  /// Number of mip levels (level 0 is full size, the last is 1 x 1).
  int levels() const { return static_cast<int>(levels_.size()); }
  int level_width(int level) const { return levels_[level].width; }
  int level_height(int level) const { return levels_[level].height; }

  /// Texel (x, y) of a level, wrapped, as 0x00BBGGRR.
  std::uint32_t texel(int x, int y, int level = 0) const {
    const Level& l = levels_[level];
    return texels_[l.offset + (static_cast<std::size_t>(y & l.height_mask) << l.width_log2) +
                   static_cast<std::size_t>(x & l.width_mask)];
  }
  /// Texel as RGB.
  Rgb rgb(int x, int y, int level = 0) const {
    const std::uint32_t c = texel(x, y, level);
    return {static_cast<std::uint8_t>(c), static_cast<std::uint8_t>(c >> 8),
            static_cast<std::uint8_t>(c >> 16)};
  }
  /// Mean colour (0..255 per channel), from the 1 x 1 level.
  Eigen::Vector3f mean_rgb() const;

  /// One mip level, for sampling many texels of the same level without re-deriving its layout.
  class LevelView {
   public:
    /// Bilinear sample at level-0 texel coordinates (s, t), wrapped; returns 0x00BBGGRR.
    /// Integer weights (1/256), so results are identical everywhere.
    [[gnu::always_inline]] std::uint32_t sample(float s, float t) const {
      float x = s * scale_ - 0.5f;
      float y = t * scale_ - 0.5f;
      // Bounded so the int conversion is defined; far beyond any texture coordinate we produce.
      x = std::min(std::max(x, -1e8f), 1e8f);
      y = std::min(std::max(y, -1e8f), 1e8f);
      int xi = static_cast<int>(x);
      xi -= x < static_cast<float>(xi);
      int yi = static_cast<int>(y);
      yi -= y < static_cast<float>(yi);
      const auto fx = static_cast<std::uint32_t>((x - static_cast<float>(xi)) * 256.0f);
      const auto fy = static_cast<std::uint32_t>((y - static_cast<float>(yi)) * 256.0f);
      const std::uint32_t* r0 = texels_ + (static_cast<std::size_t>(yi & height_mask_) << width_log2_);
      const std::uint32_t* r1 = texels_ + (static_cast<std::size_t>((yi + 1) & height_mask_) << width_log2_);
      const auto c0 = static_cast<std::size_t>(xi & width_mask_);
      const auto c1 = static_cast<std::size_t>((xi + 1) & width_mask_);
      return lerp(lerp(r0[c0], r0[c1], fx), lerp(r1[c0], r1[c1], fx), fy);
    }

    /// sample() for n <= kMaxRun coordinates at once, written as three loops (coordinates,
    /// texel gather, interpolation) that compilers vectorize; same results as sample().
    static constexpr int kMaxRun = 64;
    void sample_run(const float* s, const float* t, int n, std::uint32_t* out) const {
      std::uint32_t i00[kMaxRun], i01[kMaxRun], i10[kMaxRun], i11[kMaxRun], fxs[kMaxRun], fys[kMaxRun];
      for (int j = 0; j < n; ++j) {
        float x = s[j] * scale_ - 0.5f;
        float y = t[j] * scale_ - 0.5f;
        x = std::min(std::max(x, -1e8f), 1e8f);
        y = std::min(std::max(y, -1e8f), 1e8f);
        int xi = static_cast<int>(x);
        xi -= x < static_cast<float>(xi);
        int yi = static_cast<int>(y);
        yi -= y < static_cast<float>(yi);
        fxs[j] = static_cast<std::uint32_t>((x - static_cast<float>(xi)) * 256.0f);
        fys[j] = static_cast<std::uint32_t>((y - static_cast<float>(yi)) * 256.0f);
        const auto r0 = static_cast<std::uint32_t>(yi & height_mask_) << width_log2_;
        const auto r1 = static_cast<std::uint32_t>((yi + 1) & height_mask_) << width_log2_;
        const auto c0 = static_cast<std::uint32_t>(xi & width_mask_);
        const auto c1 = static_cast<std::uint32_t>((xi + 1) & width_mask_);
        i00[j] = r0 + c0;
        i01[j] = r0 + c1;
        i10[j] = r1 + c0;
        i11[j] = r1 + c1;
      }
      std::uint32_t t00[kMaxRun], t01[kMaxRun], t10[kMaxRun], t11[kMaxRun];
      for (int j = 0; j < n; ++j) {
        t00[j] = texels_[i00[j]];
        t01[j] = texels_[i01[j]];
        t10[j] = texels_[i10[j]];
        t11[j] = texels_[i11[j]];
      }
      for (int j = 0; j < n; ++j) {
        out[j] = lerp(lerp(t00[j], t01[j], fxs[j]), lerp(t10[j], t11[j], fxs[j]), fys[j]);
      }
    }

   private:
    friend class Texture;
    const std::uint32_t* texels_ = nullptr;
    int width_log2_ = 0, width_mask_ = 0, height_mask_ = 0;
    float scale_ = 1.0f;
  };

  /// A view of mip `level` (clamped to the pyramid).
  LevelView level_view(int level) const {
    const Level& l = levels_[static_cast<std::size_t>(std::min(std::max(level, 0), levels() - 1))];
    LevelView v;
    v.texels_ = texels_.data() + l.offset;
    v.width_log2_ = l.width_log2;
    v.width_mask_ = l.width_mask;
    v.height_mask_ = l.height_mask;
    v.scale_ = l.scale;
    return v;
  }

  /// Bilinear sample at level-0 texel coordinates (s, t) on mip `level` (clamped), wrapped.
  std::uint32_t sample(float s, float t, int level) const { return level_view(level).sample(s, t); }

 private:
  struct Level {
    int width = 0, height = 0;
    int width_log2 = 0;
    int width_mask = 0, height_mask = 0;
    float scale = 1.0f;  // 2^-level
    std::size_t offset = 0;
  };
  // Two 8-bit lanes at a time; f in [0, 256]. No lane overflows: 255 * 256 < 2^16.
  [[gnu::always_inline]] static std::uint32_t lerp(std::uint32_t a, std::uint32_t b, std::uint32_t f) {
    const std::uint32_t g = 256 - f;
    const std::uint32_t rb = (((a & 0xFF00FFu) * g + (b & 0xFF00FFu) * f) >> 8) & 0xFF00FFu;
    const std::uint32_t ga =
        ((((a >> 8) & 0xFF00FFu) * g + ((b >> 8) & 0xFF00FFu) * f) >> 8) & 0xFF00FFu;
    return rb | (ga << 8);
  }

  std::vector<Level> levels_;
  std::vector<std::uint32_t> texels_;  // all levels, 0x00BBGGRR
};

/// What a procedural texture depicts. Scales are given for the intended metres per texel
/// (see SceneBuilder); every kind tiles seamlessly.
enum class TextureKind : std::uint8_t {
  kSolid,         ///< one colour (TextureSpec::color), 4 x 4
  kFloorTiles,    ///< ceramic tiles, 4 x 4 per texture, grout, per-tile shade, terrazzo speckle
  kPlainFloor,    ///< near-uniform floor (linoleum/concrete), faint low-frequency noise
  kWallpaper,     ///< patterned wallpaper: diamond motif grid and stains
  kBrick,         ///< brick courses with mortar
  kPaintedWall,   ///< painted plaster with visible blotches and scuffs (moderate texture)
  kPlainWall,     ///< near-uniform paint, +-3 levels of noise: starves point features
  kCeilingTiles,  ///< suspended ceiling grid
  kPoster,        ///< random shapes, letter-like strokes and a frame: many corners
  kBookshelf,     ///< four shelf boards with book spines of random width, height and colour
  kWood,          ///< wood grain
  kDoor,          ///< a panelled door leaf with a handle (fitted to the door)
  kFacade,        ///< 2 x 2 window cells of a building front (glass, frames, sills)
  kAsphalt,       ///< grainy asphalt
  kPavement,      ///< concrete slabs with seams
  kConcrete,      ///< rough concrete (curbs, posts)
  kGrass,         ///< grass
  kSnow,          ///< white, almost texture-free snow
  kShirt,         ///< clothing top (plain or striped)
  kTrousers,      ///< clothing bottom
  kHead,          ///< hair above, skin below, eyes on one side (x in [0.5, 1) of the width)
  kCarBody,       ///< car side: paint, character line, two wheels (fitted, 256 x 64)
  kCarFront,      ///< car front/back: lights and grille (fitted)
  kCarWindow,     ///< cabin: dark glass with pillars (fitted)
  kCardboard,     ///< cardboard box with tape and print
  kFoliage,       ///< tree canopy
  kRampDeck,      ///< brushed concrete panel of a ramp: a joint at its edges, transverse
                  ///< anti-slip grooves every 16 texels (rows), stains and grit
};

/// Parameters of a procedural texture.
struct TextureSpec {
  TextureKind kind = TextureKind::kSolid;
  std::uint64_t seed = 0;
  /// Base colour for kSolid; with `use_color` also the base colour of kPlainWall, kPlainFloor,
  /// kSnow and the paint of kCarBody / kCarFront / kCarWindow (otherwise picked from the seed).
  Rgb color = {200, 200, 200};
  /// See `color`; for kDoor it selects a plain painted door instead of a panelled wooden one.
  bool use_color = false;
};

/// Generates a texture; deterministic: the same spec gives identical texels everywhere.
Texture make_texture(const TextureSpec& spec);

}  // namespace sim::render
