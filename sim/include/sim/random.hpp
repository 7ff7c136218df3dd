#pragma once
/// @file
/// Seeded random numbers for the sensor models: render::Rng (SplitMix64, the same sequence on
/// every platform) plus Gaussian draws by Box-Muller (std::normal_distribution differs between
/// standard libraries).

#include <cmath>
#include <cstdint>

#include "sim/render/rng.hpp"

namespace sim {

class Random {
 public:
  explicit Random(std::uint64_t seed) : rng_(seed) {}

  /// Next 64 random bits.
  std::uint64_t next_u64() { return rng_.next(); }
  /// Uniform in [0, 1).
  double uniform() { return rng_.uniform(); }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return rng_.uniform(lo, hi); }
  /// Standard normal (Box-Muller; the second value of each pair is kept for the next call).
  double gaussian() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1 = uniform();
    while (u1 <= 0.0) u1 = uniform();
    const double u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * M_PI * u2);
    has_spare_ = true;
    return r * std::cos(2.0 * M_PI * u2);
  }
  double gaussian(double sigma) { return sigma * gaussian(); }
  /// A child stream, independent for practical purposes, for one sensor or object.
  Random split() { return Random(rng_.next()); }

 private:
  render::Rng rng_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace sim
