#pragma once
// Helpers shared by the evaluator's sources; not part of the public API.

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <span>
#include <string>
#include <string_view>

#include "api/time.hpp"
#include "slam/eval/error.hpp"

namespace slam::eval::internal {

/// A number for a message: "%g" (1, 0.02, 1e-07).
inline std::string number_text(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

/// Nanoseconds as seconds with `decimals` decimals, for a message.
inline std::string seconds_text(std::int64_t ns, int decimals = 3) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, static_cast<double>(ns) * 1e-9);
  return buf;
}

/// Largest duration option accepted (s): keeps every sum of stamps and offsets inside int64 ns.
inline constexpr double kMaxDurationS = 1e6;

/// A duration option in nanoseconds; throws EvalError unless finite and within the bounds (and
/// at least 1 ns when `must_be_positive`).
inline std::int64_t duration_ns(std::string_view name, double seconds, bool must_be_positive) {
  if (!std::isfinite(seconds) || std::abs(seconds) > kMaxDurationS ||
      (must_be_positive && !(seconds > 0.0))) {
    throw EvalError(std::string(name) + " must be " + (must_be_positive ? "> 0 and " : "") +
                    "at most 1e6 s in magnitude, got " + number_text(seconds));
  }
  const auto ns = static_cast<std::int64_t>(std::llround(seconds * 1e9));
  if (must_be_positive && ns <= 0) {
    throw EvalError(std::string(name) + " is below one nanosecond: " + number_text(seconds));
  }
  return ns;
}

/// Throws EvalError unless `scale` is finite and > 0.
inline void check_scale(double scale) {
  if (!std::isfinite(scale) || !(scale > 0.0)) {
    throw EvalError("scale must be finite and > 0, got " + number_text(scale));
  }
}

/// Throws EvalError unless `stamps` increase strictly; `which` names the trajectory.
inline void check_strictly_increasing(std::span<const api::Time> stamps, const char* which) {
  for (std::size_t i = 1; i < stamps.size(); ++i) {
    if (!(stamps[i - 1] < stamps[i])) {
      throw EvalError(std::string(which) + " stamps are not strictly increasing at index " +
                      std::to_string(i) + " (" + stamps[i - 1].to_string() + " then " +
                      stamps[i].to_string() + ")");
    }
  }
}

}  // namespace slam::eval::internal
