#pragma once
/// @file
/// The one time type of the project: every sample, estimate and command carries an api::Time.

#include <compare>
#include <cstdint>
#include <string>
#include <string_view>

namespace api {

/// A point on the project's single monotonic time base, in integer nanoseconds.
/// In simulation it is sim time; on a dataset it is the dataset's stamps; files carry seconds with
/// at least 6 decimals (TUM convention) and are converted exactly, without a detour through double.
class Time {
 public:
  constexpr Time() = default;
  static constexpr Time from_ns(std::int64_t ns) { return Time(ns); }
  /// From seconds as a double (rounded to the nearest nanosecond).
  static Time from_seconds(double seconds);
  /// Parses a decimal seconds string such as "1305031102.175304" exactly.
  /// Throws std::invalid_argument on anything that is not a plain decimal number.
  static Time parse_seconds(std::string_view text);

  constexpr std::int64_t ns() const { return ns_; }
  constexpr double seconds() const { return static_cast<double>(ns_) * 1e-9; }
  /// Seconds with 9 decimals, exact: the inverse of parse_seconds.
  std::string to_string() const;

  constexpr auto operator<=>(const Time&) const = default;

 private:
  constexpr explicit Time(std::int64_t ns) : ns_(ns) {}
  std::int64_t ns_ = 0;
};

/// Signed difference a - b in seconds.
inline double seconds_between(Time a, Time b) { return static_cast<double>(a.ns() - b.ns()) * 1e-9; }

/// Offset a time by a duration in seconds.
Time operator+(Time t, double seconds);

}  // namespace api
