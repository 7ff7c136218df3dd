// Procedural texture generators. Integer arithmetic throughout (plus exact IEEE operations in the
// Rng), so the same TextureSpec produces the same bytes with every compiler and library.
#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "sim/render/rng.hpp"
#include "sim/render/texture.hpp"

namespace sim::render {
namespace {

struct Color {
  int r = 0, g = 0, b = 0;
};

Color operator+(Color c, int d) { return {c.r + d, c.g + d, c.b + d}; }
Color scale(Color c, int num, int den) { return {c.r * num / den, c.g * num / den, c.b * num / den}; }
Color mix(Color a, Color b, int t256) {
  return {a.r + (b.r - a.r) * t256 / 256, a.g + (b.g - a.g) * t256 / 256,
          a.b + (b.b - a.b) * t256 / 256};
}
Color from(const Rgb& c) { return {c[0], c[1], c[2]}; }

// Integer lattice hash -> 0..255.
int lattice(int gx, int gy, std::uint64_t seed) {
  const std::uint64_t h = hash_combine(seed, (static_cast<std::uint64_t>(static_cast<std::uint32_t>(gx)) << 32) |
                                                 static_cast<std::uint32_t>(gy));
  return static_cast<int>(h >> 56);
}

int smooth256(int f) {  // smoothstep on [0, 256) in fixed point
  return (f * f * (768 - 2 * f)) >> 16;
}

// Tileable value noise in 0..255 with lattice cells cx x cy texels over a w x h texture
// (cx divides w, cy divides h).
int value_noise(int x, int y, int cx, int cy, int w, int h, std::uint64_t seed) {
  const int px = w / cx, py = h / cy;
  const int gx = x / cx, gy = y / cy;
  const int fx = smooth256((x % cx) * 256 / cx);
  const int fy = smooth256((y % cy) * 256 / cy);
  const int gx1 = (gx + 1) % px, gy1 = (gy + 1) % py;
  const int a = lattice(gx, gy, seed), b = lattice(gx1, gy, seed);
  const int c = lattice(gx, gy1, seed), d = lattice(gx1, gy1, seed);
  const int top = a + ((b - a) * fx >> 8);
  const int bottom = c + ((d - c) * fx >> 8);
  return top + ((bottom - top) * fy >> 8);
}

class Canvas {
 public:
  Canvas(int w, int h, Color fill) : w_(w), h_(h), px_(static_cast<std::size_t>(w) * h, fill) {}
  int w() const { return w_; }
  int h() const { return h_; }

  Color& at(int x, int y) {
    x = ((x % w_) + w_) % w_;
    y = ((y % h_) + h_) % h_;
    return px_[static_cast<std::size_t>(y) * w_ + x];
  }
  void set(int x, int y, Color c) { at(x, y) = c; }
  void add(int x, int y, int d) { at(x, y) = at(x, y) + d; }

  // [x0, x1) x [y0, y1), wrapping.
  void rect(int x0, int y0, int x1, int y1, Color c) {
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) set(x, y, c);
  }
  void frame(int x0, int y0, int x1, int y1, int t, Color c) {
    rect(x0, y0, x1, y0 + t, c);
    rect(x0, y1 - t, x1, y1, c);
    rect(x0, y0, x0 + t, y1, c);
    rect(x1 - t, y0, x1, y1, c);
  }
  void disc(int cx, int cy, int r, Color c) {
    for (int y = -r; y <= r; ++y)
      for (int x = -r; x <= r; ++x)
        if (x * x + y * y <= r * r) set(cx + x, cy + y, c);
  }
  void triangle(int ax, int ay, int bx, int by, int cx, int cy, Color c) {
    const int x0 = std::min({ax, bx, cx}), x1 = std::max({ax, bx, cx});
    const int y0 = std::min({ay, by, cy}), y1 = std::max({ay, by, cy});
    auto edge = [](int x0e, int y0e, int x1e, int y1e, int x, int y) {
      return (x1e - x0e) * (y - y0e) - (y1e - y0e) * (x - x0e);
    };
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const int e0 = edge(ax, ay, bx, by, x, y);
        const int e1 = edge(bx, by, cx, cy, x, y);
        const int e2 = edge(cx, cy, ax, ay, x, y);
        if ((e0 >= 0 && e1 >= 0 && e2 >= 0) || (e0 <= 0 && e1 <= 0 && e2 <= 0)) set(x, y, c);
      }
    }
  }
  // Adds (noise - 128) * amplitude / 128 to every channel.
  void noise(int amplitude, int cx, int cy, std::uint64_t seed) {
    for (int y = 0; y < h_; ++y)
      for (int x = 0; x < w_; ++x)
        add(x, y, (value_noise(x, y, cx, cy, w_, h_, seed) - 128) * amplitude / 128);
  }
  // Uniform per-texel noise in [-amplitude, amplitude].
  void speckle(int amplitude, std::uint64_t seed) {
    if (amplitude <= 0) return;
    for (int y = 0; y < h_; ++y)
      for (int x = 0; x < w_; ++x) {
        const auto hsh = hash_combine(seed, static_cast<std::uint64_t>(y) * 65536u + x);
        add(x, y, static_cast<int>(hsh % static_cast<std::uint64_t>(2 * amplitude + 1)) - amplitude);
      }
  }

  Texture finish() const {
    std::vector<std::uint8_t> rgb(px_.size() * 3);
    auto clamp8 = [](int v) { return static_cast<std::uint8_t>(std::clamp(v, 0, 255)); };
    for (std::size_t i = 0; i < px_.size(); ++i) {
      rgb[3 * i] = clamp8(px_[i].r);
      rgb[3 * i + 1] = clamp8(px_[i].g);
      rgb[3 * i + 2] = clamp8(px_[i].b);
    }
    return Texture(w_, h_, rgb);
  }

 private:
  int w_, h_;
  std::vector<Color> px_;
};

template <std::size_t N>
Color pick(Rng& rng, const std::array<Color, N>& palette) {
  return palette[static_cast<std::size_t>(rng.uniform_int(0, static_cast<int>(N) - 1))];
}
// Brightness jitter (the same offset on every channel) plus +-2 of hue noise.
Color shade(Rng& rng, Color c, int amount) {
  const int d = rng.uniform_int(-amount, amount);
  return {c.r + d + rng.uniform_int(-2, 2), c.g + d + rng.uniform_int(-2, 2), c.b + d + rng.uniform_int(-2, 2)};
}
Color jitter(Rng& rng, Color c, int amount) {
  return {c.r + rng.uniform_int(-amount, amount), c.g + rng.uniform_int(-amount, amount),
          c.b + rng.uniform_int(-amount, amount)};
}

constexpr std::array<Color, 10> kVivid = {{{220, 40, 40},  {40, 90, 200},  {250, 200, 30},
                                           {30, 160, 80},  {240, 120, 20}, {130, 50, 160},
                                           {20, 20, 20},   {245, 245, 240}, {0, 170, 190},
                                           {200, 60, 120}}};
constexpr std::array<Color, 12> kBooks = {{{150, 30, 30},   {30, 60, 120},  {40, 100, 60},
                                           {180, 140, 60},  {90, 50, 30},   {215, 210, 195},
                                           {60, 60, 70},    {170, 80, 40},  {100, 30, 80},
                                           {20, 90, 110},   {210, 170, 120}, {120, 120, 40}}};
constexpr std::array<Color, 6> kPaint = {{{225, 215, 195}, {200, 212, 222}, {212, 222, 200},
                                          {236, 226, 210}, {212, 202, 222}, {230, 230, 228}}};
constexpr std::array<Color, 8> kCloth = {{{180, 30, 40},  {30, 60, 140},  {230, 230, 225},
                                          {40, 120, 70},  {240, 180, 40}, {90, 90, 95},
                                          {160, 90, 160}, {220, 110, 40}}};
constexpr std::array<Color, 6> kCarPaint = {{{200, 20, 30},  {20, 40, 110},  {225, 225, 225},
                                             {30, 30, 35},   {150, 155, 160}, {20, 100, 60}}};

Texture solid(Color c) { return Canvas(4, 4, c).finish(); }

Texture floor_tiles(Rng& rng, std::uint64_t seed) {
  // 32 x 32 tiles, each with its own shade and chips: the grout grid repeats every tile (0.30 m
  // at the indoor scale), the picture only every 9.6 m, beyond any indoor world. (256 texels
  // before: the floor looked the same every 1.2 m, which no real floor does, and place
  // recognition matched the look-alikes; in_alias still repeats whole rooms on purpose.)
  constexpr int kSize = 2048, kTile = 64, kGrout = 3;
  const std::array<Color, 4> families = {{{205, 195, 175}, {185, 185, 182}, {170, 120, 90},
                                          {215, 210, 200}}};
  const Color a = pick(rng, families);
  const bool checker = rng.chance(0.5);
  const Color b = checker ? scale(a, 3, 5) : a;
  Canvas c(kSize, kSize, a);
  for (int ty = 0; ty < kSize / kTile; ++ty) {
    for (int tx = 0; tx < kSize / kTile; ++tx) {
      const Color base = shade(rng, ((tx + ty) % 2) ? b : a, 10);
      c.rect(tx * kTile, ty * kTile, (tx + 1) * kTile, (ty + 1) * kTile, base);
      // Terrazzo chips.
      for (int k = 0; k < 28; ++k) {
        const int x = tx * kTile + rng.uniform_int(kGrout + 2, kTile - 3);
        const int y = ty * kTile + rng.uniform_int(kGrout + 2, kTile - 3);
        const int chip_kind = rng.uniform_int(0, 2);
        const Color chip = chip_kind == 0 ? scale(base, 1, 2)
                                          : (chip_kind == 1 ? base + 45 : jitter(rng, {90, 80, 70}, 30));
        c.disc(x, y, rng.uniform_int(1, 2), chip);
      }
    }
  }
  const Color grout = {110, 105, 100};
  for (int k = 0; k < kSize; k += kTile) {
    c.rect(k, 0, k + kGrout, kSize, grout);
    c.rect(0, k, kSize, k + kGrout, grout);
  }
  c.noise(10, 32, 32, hash_combine(seed, 1));
  c.speckle(6, hash_combine(seed, 2));
  return c.finish();
}

Texture plain(Rng& rng, std::uint64_t seed, Color base, int jitter_amount, int amplitude) {
  Canvas c(128, 128, shade(rng, base, jitter_amount));
  c.noise(amplitude, 64, 64, hash_combine(seed, 3));
  c.speckle(1, hash_combine(seed, 4));
  return c.finish();
}

Texture wallpaper(Rng& rng, std::uint64_t seed) {
  constexpr int kSize = 256, kCell = 32;
  const Color base = pick(rng, kPaint);
  const Color motif = jitter(rng, scale(pick(rng, kVivid), 2, 3), 10);
  Canvas c(kSize, kSize, base);
  for (int y = 0; y < kSize; y += kCell / 2) {
    c.rect(0, y, kSize, y + 1, mix(base, motif, 60));
  }
  for (int gy = 0; gy < kSize / kCell; ++gy) {
    for (int gx = 0; gx < kSize / kCell; ++gx) {
      const int cx = gx * kCell + (gy % 2) * (kCell / 2) + kCell / 4;
      const int cy = gy * kCell + kCell / 2;
      const int r = 7;
      c.triangle(cx - r, cy, cx, cy - r, cx + r, cy, mix(base, motif, 170));
      c.triangle(cx - r, cy, cx, cy + r, cx + r, cy, mix(base, motif, 170));
      c.disc(cx, cy, 2, base);
    }
  }
  c.noise(14, 64, 64, hash_combine(seed, 5));
  c.speckle(3, hash_combine(seed, 6));
  return c.finish();
}

Texture brick(Rng& rng, std::uint64_t seed) {
  constexpr int kSize = 256, kW = 64, kH = 16, kMortar = 2;
  const std::array<Color, 3> families = {{{160, 75, 55}, {175, 110, 80}, {140, 60, 50}}};
  const Color base = pick(rng, families);
  Canvas c(kSize, kSize, {190, 185, 175});
  for (int row = 0; row < kSize / kH; ++row) {
    const int off = (row % 2) * (kW / 2);
    for (int k = 0; k < kSize / kW; ++k) {
      const int x0 = off + k * kW;
      c.rect(x0 + kMortar, row * kH + kMortar, x0 + kW, (row + 1) * kH, shade(rng, base, 18));
    }
  }
  c.noise(16, 16, 16, hash_combine(seed, 7));
  c.speckle(8, hash_combine(seed, 8));
  return c.finish();
}

Texture painted_wall(Rng& rng, std::uint64_t seed) {
  constexpr int kSize = 256;
  const Color base = pick(rng, kPaint);
  Canvas c(kSize, kSize, base);
  c.noise(18, 64, 64, hash_combine(seed, 9));
  c.noise(10, 16, 16, hash_combine(seed, 10));
  for (int k = 0; k < 25; ++k) {  // scuffs and marks
    const int x = rng.uniform_int(0, kSize - 1), y = rng.uniform_int(0, kSize - 1);
    const int len = rng.uniform_int(4, 20);
    const Color m = scale(base, rng.uniform_int(120, 200), 256);
    if (rng.chance(0.5)) c.rect(x, y, x + len, y + 2, m); else c.disc(x, y, rng.uniform_int(1, 4), m);
  }
  c.speckle(4, hash_combine(seed, 11));
  return c.finish();
}

Texture ceiling_tiles(std::uint64_t seed) {
  constexpr int kSize = 256, kTile = 64;
  Canvas c(kSize, kSize, {232, 232, 228});
  for (int y = 2; y < kSize; y += 5)
    for (int x = 2 + (y / 5) % 2 * 2; x < kSize; x += 5) c.add(x, y, -22);
  for (int k = 0; k < kSize; k += kTile) {
    c.rect(k, 0, k + 2, kSize, {175, 175, 172});
    c.rect(0, k, kSize, k + 2, {175, 175, 172});
  }
  c.speckle(4, hash_combine(seed, 12));
  return c.finish();
}

Texture poster(Rng& rng, std::uint64_t seed) {
  constexpr int kSize = 256;
  const Color bg = rng.chance(0.7) ? jitter(rng, {235, 230, 215}, 15) : pick(rng, kVivid);
  Canvas c(kSize, kSize, bg);
  const int shapes = rng.uniform_int(4, 9);
  for (int k = 0; k < shapes; ++k) {
    const Color col = pick(rng, kVivid);
    const int x = rng.uniform_int(16, kSize - 16), y = rng.uniform_int(16, kSize - 96);
    const int s = rng.uniform_int(12, 56);
    switch (rng.uniform_int(0, 2)) {
      case 0: c.rect(x - s / 2, y - s / 3, x + s / 2, y + s / 3, col); break;
      case 1: c.disc(x, y, s / 2, col); break;
      default:
        c.triangle(x - s / 2, y + s / 2, x + s / 2, y + s / 2, x + rng.uniform_int(-s / 2, s / 2),
                   y - s / 2, col);
    }
  }
  // Title and lines of "text": letter-like blobs with gaps.
  const Color ink = (bg.r + bg.g + bg.b > 380) ? Color{25, 25, 30} : Color{245, 245, 240};
  int y = kSize - 84;
  for (int line = 0; line < 5 && y < kSize - 14; ++line) {
    const int h = line == 0 ? 12 : 6;
    int x = 14;
    while (x < kSize - 20) {
      const int word = rng.uniform_int(2, 7);
      for (int l = 0; l < word && x < kSize - 16; ++l) {
        const int lw = rng.uniform_int(h / 2 + 1, h);
        c.rect(x, y + rng.uniform_int(0, 1), x + lw, y + h, ink);
        if (rng.chance(0.4)) c.rect(x + 1, y + h / 3, x + lw - 1, y + h / 3 + 1, bg);
        x += lw + 2;
      }
      x += h;
    }
    y += h + 8;
  }
  c.frame(0, 0, kSize, kSize, 6, {245, 245, 245});
  c.frame(0, 0, kSize, kSize, 2, {30, 30, 30});
  c.speckle(3, hash_combine(seed, 13));
  return c.finish();
}

Texture bookshelf(Rng& rng, std::uint64_t seed) {
  constexpr int kSize = 256, kLevel = 64, kBoard = 6, kSide = 6;
  const Color wood = jitter(rng, {140, 100, 62}, 15);
  Canvas c(kSize, kSize, {45, 35, 28});
  for (int level = 0; level < kSize / kLevel; ++level) {
    const int y_top = level * kLevel;
    const int y_bottom = (level + 1) * kLevel;
    c.rect(0, y_top, kSize, y_top + kBoard, wood);
    int x = kSide;
    while (x < kSize - kSide - 4) {
      if (rng.chance(0.06)) {  // a gap
        x += rng.uniform_int(6, 18);
        continue;
      }
      const int bw = std::min(rng.uniform_int(4, 12), kSize - kSide - x);
      const int bh = rng.uniform_int(34, kLevel - kBoard - 4);
      const Color col = jitter(rng, pick(rng, kBooks), 14);
      c.rect(x, y_bottom - bh, x + bw, y_bottom, col);
      if (rng.chance(0.5)) c.rect(x, y_bottom - bh + 4, x + bw, y_bottom - bh + 7, col + 55);
      if (rng.chance(0.3)) c.rect(x, y_bottom - 10, x + bw, y_bottom - 8, scale(col, 1, 2));
      c.rect(x + bw - 1, y_bottom - bh, x + bw, y_bottom, scale(col, 2, 3));
      x += bw;
    }
  }
  c.rect(0, 0, kSide, kSize, wood);
  c.rect(kSize - kSide, 0, kSize, kSize, wood);
  c.rect(0, kSize - kBoard, kSize, kSize, wood);
  c.speckle(3, hash_combine(seed, 14));
  return c.finish();
}

Texture wood(Rng& rng, std::uint64_t seed) {
  constexpr int kSize = 256;
  Canvas c(kSize, kSize, jitter(rng, {150, 105, 65}, 20));
  c.noise(26, 64, 4, hash_combine(seed, 15));
  c.noise(10, 16, 2, hash_combine(seed, 16));
  c.speckle(3, hash_combine(seed, 17));
  return c.finish();
}

Texture door(Rng& rng, std::uint64_t seed, bool sparse) {
  constexpr int kW = 128, kH = 256;
  const Color base = sparse ? jitter(rng, {205, 200, 190}, 6) : jitter(rng, {130, 85, 50}, 15);
  Canvas c(kW, kH, base);
  if (!sparse) {
    c.noise(18, 64, 4, hash_combine(seed, 18));
    const Color dark = scale(base, 3, 5), light = base + 30;
    for (const auto& [y0, y1] : {std::pair{20, 120}, std::pair{136, 236}}) {
      c.frame(18, y0, kW - 18, y1, 3, dark);
      c.frame(21, y0 + 3, kW - 15, y1 + 3, 2, light);
    }
  }
  c.frame(0, 0, kW, kH, 4, scale(base, 2, 3));
  c.disc(kW - 20, kH / 2 + 4, 5, {200, 195, 180});
  c.disc(kW - 20, kH / 2 + 4, 2, {90, 90, 90});
  c.speckle(2, hash_combine(seed, 19));
  return c.finish();
}

Texture facade(Rng& rng, std::uint64_t seed) {
  constexpr int kSize = 256, kCell = 128;
  const std::array<Color, 4> walls = {{{172, 166, 156}, {150, 82, 62}, {212, 202, 182}, {120, 120, 125}}};
  const Color wall = jitter(rng, pick(rng, walls), 10);
  Canvas c(kSize, kSize, wall);
  c.noise(14, 16, 16, hash_combine(seed, 20));
  const int ww = rng.uniform_int(50, 80), wh = rng.uniform_int(60, 84);
  const Color frame_col = rng.chance(0.5) ? Color{235, 235, 230} : Color{50, 50, 55};
  for (int gy = 0; gy < 2; ++gy) {
    for (int gx = 0; gx < 2; ++gx) {
      const int x0 = gx * kCell + (kCell - ww) / 2, y0 = gy * kCell + 22;
      for (int y = 0; y < wh; ++y) {
        const Color glass = mix(Color{70, 90, 115}, Color{130, 150, 170}, y * 256 / wh);
        c.rect(x0, y0 + y, x0 + ww, y0 + y + 1, glass);
      }
      if (rng.chance(0.3)) c.rect(x0, y0, x0 + ww, y0 + wh / 2, {200, 190, 160});  // blind
      c.frame(x0 - 4, y0 - 4, x0 + ww + 4, y0 + wh + 4, 4, frame_col);
      c.rect(x0 + ww / 2 - 1, y0, x0 + ww / 2 + 2, y0 + wh, frame_col);
      c.rect(x0 - 8, y0 + wh + 4, x0 + ww + 8, y0 + wh + 10, {200, 200, 195});
    }
    c.rect(0, gy * kCell, kSize, gy * kCell + 5, scale(wall, 4, 5));
  }
  c.speckle(5, hash_combine(seed, 21));
  return c.finish();
}

Texture asphalt(Rng& rng, std::uint64_t seed) {
  constexpr int kSize = 256;
  Canvas c(kSize, kSize, shade(rng, {88, 88, 90}, 6));
  c.noise(10, 32, 32, hash_combine(seed, 22));
  c.speckle(22, hash_combine(seed, 23));
  for (int k = 0; k < 300; ++k)
    c.disc(rng.uniform_int(0, kSize - 1), rng.uniform_int(0, kSize - 1), 1, shade(rng, {140, 138, 135}, 25));
  return c.finish();
}

Texture pavement(Rng& rng, std::uint64_t seed) {
  // 64 x 64 slabs of their own shade: the joints repeat every slab (0.5 m outdoors), the picture
  // every 32 m (it repeated every 2 m before, as no real paving does).
  constexpr int kSize = 4096, kSlab = 64;
  const Color base = shade(rng, {170, 165, 158}, 8);
  Canvas c(kSize, kSize, base);
  for (int y = 0; y < kSize; y += kSlab)
    for (int x = 0; x < kSize; x += kSlab) c.rect(x, y, x + kSlab, y + kSlab, shade(rng, base, 10));
  for (int k = 0; k < kSize; k += kSlab) {
    c.rect(k, 0, k + 2, kSize, scale(base, 3, 5));
    c.rect(0, k, kSize, k + 2, scale(base, 3, 5));
  }
  c.noise(10, 32, 32, hash_combine(seed, 24));
  c.speckle(10, hash_combine(seed, 25));
  return c.finish();
}

Texture concrete(Rng& rng, std::uint64_t seed) {
  Canvas c(128, 128, shade(rng, {160, 158, 152}, 8));
  c.noise(12, 16, 16, hash_combine(seed, 26));
  c.speckle(8, hash_combine(seed, 27));
  return c.finish();
}

Texture grass(Rng& rng, std::uint64_t seed) {
  constexpr int kSize = 256;
  Canvas c(kSize, kSize, jitter(rng, {72, 118, 52}, 8));
  c.noise(18, 32, 32, hash_combine(seed, 28));
  for (int y = 0; y < kSize; ++y)
    for (int x = 0; x < kSize; ++x) {
      const auto h = hash_combine(seed ^ 0x6A55, static_cast<std::uint64_t>(y) * 4096 + x);
      c.at(x, y).g += static_cast<int>(h % 61) - 30;
    }
  return c.finish();
}

Texture snow(Rng& rng, std::uint64_t seed, const TextureSpec& spec) {
  const Color base = spec.use_color ? from(spec.color) : shade(rng, {238, 242, 248}, 3);
  Canvas c(128, 128, base);
  c.noise(4, 64, 64, hash_combine(seed, 29));
  c.speckle(2, hash_combine(seed, 30));
  return c.finish();
}

Texture shirt(Rng& rng, std::uint64_t seed) {
  Canvas c(128, 128, jitter(rng, pick(rng, kCloth), 12));
  if (rng.chance(0.5)) {
    const Color stripe = pick(rng, kCloth);
    for (int y = 0; y < 128; y += 16) c.rect(0, y, 128, y + 6, stripe);
  }
  c.noise(12, 8, 8, hash_combine(seed, 31));
  c.speckle(6, hash_combine(seed, 32));
  return c.finish();
}

Texture trousers(Rng& rng, std::uint64_t seed) {
  const std::array<Color, 4> cols = {{{35, 45, 80}, {30, 30, 32}, {150, 130, 95}, {80, 80, 85}}};
  const Color base = jitter(rng, pick(rng, cols), 8);
  Canvas c(128, 128, base);
  c.rect(62, 20, 66, 128, scale(base, 1, 2));
  c.noise(10, 8, 32, hash_combine(seed, 33));
  c.speckle(5, hash_combine(seed, 34));
  return c.finish();
}

Texture head(Rng& rng, std::uint64_t seed) {
  const std::array<Color, 4> skins = {{{235, 195, 165}, {200, 150, 110}, {140, 95, 65}, {90, 60, 40}}};
  const std::array<Color, 4> hairs = {{{30, 22, 18}, {90, 60, 35}, {210, 180, 110}, {120, 120, 120}}};
  Canvas c(64, 64, pick(rng, skins));
  c.rect(0, 0, 64, 22, pick(rng, hairs));
  c.disc(42, 30, 2, {30, 30, 30});
  c.disc(56, 30, 2, {30, 30, 30});
  c.rect(44, 46, 56, 48, {150, 70, 70});
  c.speckle(4, hash_combine(seed, 35));
  return c.finish();
}

Texture car_body(Rng& rng, std::uint64_t seed, Color paint) {
  Canvas c(256, 64, paint);
  c.noise(8, 64, 16, hash_combine(seed, 36));
  c.rect(0, 22, 256, 24, paint + 45);
  c.rect(100, 4, 102, 56, scale(paint, 1, 2));
  c.rect(164, 4, 166, 56, scale(paint, 1, 2));
  c.rect(0, 58, 256, 64, {30, 30, 30});
  for (int cx : {52, 204}) {
    c.disc(cx, 60, 24, {20, 20, 22});
    c.disc(cx, 60, 11, {150, 150, 155});
    c.disc(cx, 60, 4, {60, 60, 60});
  }
  c.rect(118, 30, 130, 33, {200, 200, 200});
  c.rect(182, 30, 194, 33, {200, 200, 200});
  (void)rng;
  return c.finish();
}

Texture car_front(Color paint, std::uint64_t seed) {
  Canvas c(128, 64, paint);
  c.rect(6, 10, 30, 24, {245, 240, 210});
  c.rect(98, 10, 122, 24, {245, 240, 210});
  c.rect(36, 14, 92, 34, {30, 30, 32});
  for (int x = 38; x < 92; x += 6) c.rect(x, 16, x + 2, 32, {90, 90, 90});
  c.rect(0, 44, 128, 56, {35, 35, 35});
  c.rect(48, 46, 80, 54, {235, 235, 235});
  c.speckle(3, hash_combine(seed, 37));
  return c.finish();
}

Texture car_window(Color paint, std::uint64_t seed) {
  Canvas c(256, 64, paint);
  for (int y = 6; y < 64; ++y) c.rect(0, y, 256, y + 1, mix(Color{35, 45, 55}, Color{90, 105, 120}, (y - 6) * 256 / 58));
  for (int x : {0, 118, 246}) c.rect(x, 0, x + 10, 64, paint);
  c.speckle(3, hash_combine(seed, 38));
  return c.finish();
}

Texture cardboard(Rng& rng, std::uint64_t seed) {
  Canvas c(128, 128, jitter(rng, {182, 136, 86}, 10));
  c.noise(10, 32, 4, hash_combine(seed, 39));
  c.rect(0, 56, 128, 72, {205, 178, 128});
  for (int k = 0; k < 4; ++k) {
    const int x = rng.uniform_int(10, 100), y = rng.uniform_int(10, 40);
    c.rect(x, y, x + rng.uniform_int(6, 20), y + rng.uniform_int(3, 10), {60, 45, 35});
  }
  c.triangle(20, 110, 36, 90, 52, 110, {60, 45, 35});
  c.speckle(4, hash_combine(seed, 40));
  return c.finish();
}

Texture foliage(Rng& rng, std::uint64_t seed) {
  Canvas c(128, 128, jitter(rng, {55, 95, 40}, 10));
  c.noise(40, 16, 16, hash_combine(seed, 41));
  c.noise(25, 4, 4, hash_combine(seed, 42));
  return c.finish();
}

Texture ramp_deck(Rng& rng, std::uint64_t seed) {
  constexpr int kSize = 256, kGroove = 16;
  const Color base = shade(rng, {176, 172, 164}, 6);
  Canvas c(kSize, kSize, base);
  c.noise(14, 64, 64, hash_combine(seed, 43));  // cast panel blotches
  c.noise(8, 8, 8, hash_combine(seed, 44));
  for (int y = kGroove / 2; y < kSize; y += kGroove) {  // grooves across the slope
    for (int x = 0; x < kSize; ++x) {
      c.add(x, y, -26);
      c.add(x, y + 1, -14);
      c.add(x, y - 1, 10);  // the lit lip of the groove
    }
  }
  c.rect(0, 0, kSize, 3, scale(base, 3, 5));  // panel joints
  c.rect(0, 0, 3, kSize, scale(base, 3, 5));
  for (int k = 0; k < 6; ++k) {  // stains
    const Color m = scale(base, rng.uniform_int(200, 235), 256);
    c.disc(rng.uniform_int(8, kSize - 8), rng.uniform_int(8, kSize - 8), rng.uniform_int(4, 12), m);
  }
  for (int k = 0; k < 260; ++k) {  // grit: dots of 1 x 1 to 2 x 2 texels
    const int x = rng.uniform_int(0, kSize - 1), y = rng.uniform_int(0, kSize - 1);
    const int size = rng.uniform_int(1, 2);
    c.rect(x, y, x + size, y + size, shade(rng, {128, 124, 118}, 25));
  }
  c.speckle(10, hash_combine(seed, 45));
  return c.finish();
}

}  // namespace

Texture make_texture(const TextureSpec& spec) {
  Rng rng(hash_combine(spec.seed, static_cast<std::uint64_t>(spec.kind) + 1));
  const std::uint64_t seed = hash_combine(spec.seed, 0xC0FFEEULL + static_cast<std::uint64_t>(spec.kind));
  switch (spec.kind) {
    case TextureKind::kSolid: return solid(from(spec.color));
    case TextureKind::kFloorTiles: return floor_tiles(rng, seed);
    case TextureKind::kPlainFloor:
      return plain(rng, seed, spec.use_color ? from(spec.color) : Color{150, 142, 128}, 6, 4);
    case TextureKind::kWallpaper: return wallpaper(rng, seed);
    case TextureKind::kBrick: return brick(rng, seed);
    case TextureKind::kPaintedWall: return painted_wall(rng, seed);
    case TextureKind::kPlainWall:
      return plain(rng, seed, spec.use_color ? from(spec.color) : Color{226, 222, 214}, 4, 3);
    case TextureKind::kCeilingTiles: return ceiling_tiles(seed);
    case TextureKind::kPoster: return poster(rng, seed);
    case TextureKind::kBookshelf: return bookshelf(rng, seed);
    case TextureKind::kWood: return wood(rng, seed);
    case TextureKind::kDoor: return door(rng, seed, spec.use_color);
    case TextureKind::kFacade: return facade(rng, seed);
    case TextureKind::kAsphalt: return asphalt(rng, seed);
    case TextureKind::kPavement: return pavement(rng, seed);
    case TextureKind::kConcrete: return concrete(rng, seed);
    case TextureKind::kGrass: return grass(rng, seed);
    case TextureKind::kSnow: return snow(rng, seed, spec);
    case TextureKind::kShirt: return shirt(rng, seed);
    case TextureKind::kTrousers: return trousers(rng, seed);
    case TextureKind::kHead: return head(rng, seed);
    case TextureKind::kCarBody:
      return car_body(rng, seed, spec.use_color ? from(spec.color) : pick(rng, kCarPaint));
    case TextureKind::kCarFront:
      return car_front(spec.use_color ? from(spec.color) : pick(rng, kCarPaint), seed);
    case TextureKind::kCarWindow:
      return car_window(spec.use_color ? from(spec.color) : pick(rng, kCarPaint), seed);
    case TextureKind::kCardboard: return cardboard(rng, seed);
    case TextureKind::kFoliage: return foliage(rng, seed);
    case TextureKind::kRampDeck: return ramp_deck(rng, seed);
  }
  return solid(from(spec.color));
}

}  // namespace sim::render
