#include "api/time.hpp"

#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace api {

Time Time::from_seconds(double seconds) {
  if (!std::isfinite(seconds) || std::abs(seconds) > 9.2e9) {
    throw std::invalid_argument("time out of range: " + std::to_string(seconds) + " s");
  }
  return Time(static_cast<std::int64_t>(std::llround(seconds * 1e9)));
}

Time Time::parse_seconds(std::string_view text) {
  const std::string_view original = text;
  auto fail = [&]() -> Time {
    throw std::invalid_argument("not a timestamp in seconds: '" + std::string(original) + "'");
  };
  if (text.empty()) return fail();
  bool negative = false;
  if (text.front() == '-' || text.front() == '+') {
    negative = text.front() == '-';
    text.remove_prefix(1);
  }
  std::int64_t whole = 0;
  std::int64_t frac_ns = 0;
  int whole_digits = 0;
  int frac_digits = 0;
  std::size_t i = 0;
  for (; i < text.size() && text[i] != '.'; ++i) {
    const char c = text[i];
    if (c < '0' || c > '9') return fail();
    if (++whole_digits > 10) return fail();  // beyond year 2286: not a stamp we take
    whole = whole * 10 + (c - '0');
  }
  if (i < text.size()) {  // text[i] == '.'
    ++i;
    for (; i < text.size(); ++i) {
      const char c = text[i];
      if (c < '0' || c > '9') return fail();
      if (frac_digits < 9) {
        frac_ns = frac_ns * 10 + (c - '0');
      } else if (frac_digits == 9 && c >= '5') {
        frac_ns += 1;  // round half up on the tenth decimal
      }
      ++frac_digits;
    }
    if (frac_digits == 0 && whole_digits == 0) return fail();
  }
  if (whole_digits == 0 && frac_digits == 0) return fail();
  for (int d = std::min(frac_digits, 9); d < 9; ++d) frac_ns *= 10;
  const std::int64_t ns = whole * 1'000'000'000 + frac_ns;
  return Time(negative ? -ns : ns);
}

std::string Time::to_string() const {
  const bool negative = ns_ < 0;
  const std::uint64_t mag = negative ? static_cast<std::uint64_t>(-(ns_ + 1)) + 1
                                     : static_cast<std::uint64_t>(ns_);
  char buf[40];
  std::snprintf(buf, sizeof buf, "%s%llu.%09llu", negative ? "-" : "",
                static_cast<unsigned long long>(mag / 1'000'000'000ULL),
                static_cast<unsigned long long>(mag % 1'000'000'000ULL));
  return buf;
}

Time operator+(Time t, double seconds) {
  return Time::from_ns(t.ns() + static_cast<std::int64_t>(std::llround(seconds * 1e9)));
}

}  // namespace api
