#pragma once
/// @file
/// The simulator's small deterministic random number generator.
///
/// Everything random in sim_render (texture contents, furniture placement, depth and colour
/// noise) is drawn from SplitMix64 (Steele, Lea & Flood 2014) through integer arithmetic and
/// exact IEEE operations only, so a seed gives the same bytes with every compiler and standard
/// library. Never use std::rand or the standard <random> distributions here: their outputs differ
/// between standard libraries.

#include <cstdint>

namespace sim::render {

/// The SplitMix64 finalizer: a bijective 64-bit mix with good avalanche (used as a hash).
constexpr std::uint64_t mix64(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

/// Hash of two values (order matters); for deriving sub-seeds: hash_combine(seed, stream).
constexpr std::uint64_t hash_combine(std::uint64_t a, std::uint64_t b) {
  return mix64(a ^ (mix64(b + 0x9E3779B97F4A7C15ULL) + 0x632BE59BD9B4E019ULL));
}

/// Noise seed of one frame of a run: distinct, reproducible streams per frame index.
constexpr std::uint64_t frame_seed(std::uint64_t run_seed, std::uint64_t frame_index) {
  return hash_combine(hash_combine(run_seed, 0x5EED'F4A3EULL), frame_index);
}

/// SplitMix64 generator. Cheap to copy; copies continue the same stream.
class Rng {
 public:
  explicit constexpr Rng(std::uint64_t seed) : state_(seed) {}

  /// Next 64 random bits.
  constexpr std::uint64_t next() {
    state_ += 0x9E3779B97F4A7C15ULL;
    return mix64(state_);
  }
  /// Uniform in [0, 1) with 53 random bits (exact, portable).
  constexpr double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  /// Uniform in [lo, hi).
  constexpr double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [lo, hi] (inclusive; multiply-shift mapping, bias below 2^-32).
  constexpr int uniform_int(int lo, int hi) {
    const std::uint64_t range = static_cast<std::uint64_t>(static_cast<std::int64_t>(hi) - lo) + 1;
    return lo + static_cast<int>(((next() >> 32) * range) >> 32);
  }
  /// True with probability p.
  constexpr bool chance(double p) { return uniform() < p; }
  /// An independent generator for a named sub-stream (does not advance this one).
  constexpr Rng fork(std::uint64_t stream) const { return Rng(hash_combine(state_, stream)); }

 private:
  std::uint64_t state_;
};

}  // namespace sim::render
