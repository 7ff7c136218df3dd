#include "sim/render/texture.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <stdexcept>

#include "sim/render/rng.hpp"

namespace sim::render {
namespace {

std::vector<std::uint8_t> bytes_of(const Texture& t) {
  std::vector<std::uint8_t> out;
  for (int y = 0; y < t.height(); ++y)
    for (int x = 0; x < t.width(); ++x) {
      const Rgb c = t.rgb(x, y);
      out.insert(out.end(), c.begin(), c.end());
    }
  return out;
}

TEST(TextureTest, RejectsSizesThatAreNotPowersOfTwo) {
  EXPECT_THROW(Texture(3, 4, std::vector<std::uint8_t>(36)), std::invalid_argument);
  EXPECT_THROW(Texture(4, 4, std::vector<std::uint8_t>(10)), std::invalid_argument);
  EXPECT_NO_THROW(Texture(8, 2, std::vector<std::uint8_t>(48)));
}

TEST(TextureTest, MipPyramidAveragesAndEndsAtOneTexel) {
  // 2 x 2: black, white / red, blue.
  const Texture t(2, 2, {0, 0, 0, 255, 255, 255, 255, 0, 0, 0, 0, 255});
  ASSERT_EQ(t.levels(), 2);
  EXPECT_EQ(t.level_width(1), 1);
  const Rgb m = t.rgb(0, 0, 1);
  EXPECT_EQ(m[0], 128);  // (0 + 255 + 255 + 0 + 2) / 4
  EXPECT_EQ(m[1], 64);
  EXPECT_EQ(m[2], 128);
  EXPECT_FLOAT_EQ(t.mean_rgb().x(), 128.0f);
  const Texture wide(8, 2, std::vector<std::uint8_t>(48, 10));
  EXPECT_EQ(wide.levels(), 4);  // 8x2, 4x1, 2x1, 1x1
  EXPECT_EQ(wide.level_height(1), 1);
}

TEST(TextureTest, BilinearSampleHitsTexelCentresAndWraps) {
  std::vector<std::uint8_t> rgb(4 * 4 * 3);
  for (int i = 0; i < 16; ++i) rgb[3 * i] = static_cast<std::uint8_t>(i * 16);  // red = 16 * index
  const Texture t(4, 4, rgb);
  // Texel (1, 2) has its centre at (1.5, 2.5).
  EXPECT_EQ(t.sample(1.5f, 2.5f, 0) & 0xFFu, (2u * 4 + 1) * 16);
  // Wrapping: the same texel one period away, also negative.
  EXPECT_EQ(t.sample(1.5f + 4.0f, 2.5f - 8.0f, 0) & 0xFFu, (2u * 4 + 1) * 16);
  // Half-way between texels (1,2) and (2,2): the average.
  EXPECT_EQ(t.sample(2.0f, 2.5f, 0) & 0xFFu, (9u * 16 + 10u * 16) / 2);
}

TEST(TextureTest, SameSpecGivesIdenticalBytesAndSeedsDiffer) {
  for (TextureKind kind : {TextureKind::kFloorTiles, TextureKind::kPoster, TextureKind::kBookshelf,
                           TextureKind::kFacade, TextureKind::kPlainWall, TextureKind::kAsphalt}) {
    TextureSpec a{kind, 17};
    TextureSpec b{kind, 18};
    EXPECT_EQ(bytes_of(make_texture(a)), bytes_of(make_texture(a))) << static_cast<int>(kind);
    EXPECT_NE(bytes_of(make_texture(a)), bytes_of(make_texture(b))) << static_cast<int>(kind);
  }
}

// Place recognition on the simulator's floors needs a floor that does not look the same a few
// tiles on (the 256-texel floor before repeated every 1.2 m indoors and 2 m outdoors): every
// 64-texel tile of the floor and pavement textures differs from the first one in most texels.
TEST(TextureTest, FloorAndPavementTilesAreAllDifferent) {
  for (TextureKind kind : {TextureKind::kFloorTiles, TextureKind::kPavement}) {
    const Texture t = make_texture({kind, 5});
    ASSERT_GE(t.width(), 2048) << static_cast<int>(kind);
    constexpr int kTile = 64;
    int tiles = 0, worst_differing = kTile * kTile;
    for (int ty = 0; ty < t.height(); ty += kTile)
      for (int tx = 0; tx < t.width(); tx += kTile) {
        if (tx == 0 && ty == 0) continue;
        int differing = 0;
        for (int y = 0; y < kTile; ++y)
          for (int x = 0; x < kTile; ++x) differing += t.texel(tx + x, ty + y) != t.texel(x, y);
        worst_differing = std::min(worst_differing, differing);
        ++tiles;
      }
    EXPECT_GT(tiles, 1000) << static_cast<int>(kind);
    // The grout / joint lines are alike in every tile; the rest is not.
    EXPECT_GT(worst_differing, kTile * kTile / 2) << static_cast<int>(kind);
  }
}

// Texture bytes are produced with integer arithmetic only: the same on every platform. These
// checksums pin them; update them deliberately when a generator changes.
TEST(TextureTest, GoldenChecksumsArePortable) {
  auto checksum = [](const Texture& t) {
    std::uint64_t h = 0;
    for (std::uint8_t b : bytes_of(t)) h = hash_combine(h, b);
    return h;
  };
  const std::uint64_t tiles = checksum(make_texture({TextureKind::kFloorTiles, 1}));
  const std::uint64_t poster = checksum(make_texture({TextureKind::kPoster, 1}));
  RecordProperty("tiles", std::to_string(tiles));
  RecordProperty("poster", std::to_string(poster));
  EXPECT_EQ(tiles, 6427924003058986439ULL) << "tiles checksum";
  EXPECT_EQ(poster, 17935221130279439600ULL) << "poster checksum";
}

TEST(TextureTest, RngIsTheReferenceSplitMix64) {
  // First outputs of SplitMix64 seeded with 1234567 (reference values from Vigna's splitmix64.c).
  Rng rng(1234567);
  EXPECT_EQ(rng.next(), 6457827717110365317ULL);
  EXPECT_EQ(rng.next(), 3203168211198807973ULL);
  for (int i = 0; i < 1000; ++i) {
    const int v = rng.uniform_int(-3, 5);
    EXPECT_GE(v, -3);
    EXPECT_LE(v, 5);
    const double u = rng.uniform();
    EXPECT_GE(u, 0.0);
    EXPECT_LT(u, 1.0);
  }
}

}  // namespace
}  // namespace sim::render
