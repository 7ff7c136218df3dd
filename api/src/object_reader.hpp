#pragma once
// Internal to robot::api: the strict reader shared by the codec files (json.cpp,
// messages_json.cpp). Not installed, not part of the public API.

#include <cmath>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "api/json.hpp"

namespace api::detail {

// Reads the keys of one JSON object, each at most once, and rejects the ones nobody read.
// Every error names the key path ("teleop.linear_mps: expected a number").
class ObjectReader {
 public:
  using json = nlohmann::json;

  ObjectReader(const json& j, std::string path) : j_(j), path_(std::move(path)) {
    if (!j_.is_object()) throw JsonError(path_ + ": expected an object");
  }

  bool has(const std::string& key) const { return j_.contains(key); }

  double number(const std::string& key, double fallback) {
    if (!take(key)) return fallback;
    return finite_number(j_.at(key), where(key));
  }

  /// A number that must be present.
  double required_number(const std::string& key) {
    require(key);
    return number(key, 0.0);
  }

  /// A number that must be present and lie in [lo, hi].
  double required_in_range(const std::string& key, double lo, double hi) {
    const double d = required_number(key);
    if (d < lo || d > hi) {
      throw JsonError(where(key) + ": out of range [" + format(lo) + ", " + format(hi) + "]");
    }
    return d;
  }

  /// A number or null (null -> NaN); absent -> fallback.
  double nullable_number(const std::string& key, double fallback) {
    if (!take(key)) return fallback;
    const json& v = j_.at(key);
    if (v.is_null()) return std::numeric_limits<double>::quiet_NaN();
    return finite_number(v, where(key));
  }

  double positive(const std::string& key, double fallback) {
    const double d = number(key, fallback);
    if (!(d > 0.0)) throw JsonError(where(key) + ": must be > 0");
    return d;
  }

  int integer(const std::string& key, int fallback) {
    if (!take(key)) return fallback;
    const json& v = j_.at(key);
    if (!v.is_number_integer()) throw JsonError(where(key) + ": expected an integer");
    return v.get<int>();
  }

  std::uint64_t unsigned_integer(const std::string& key, std::uint64_t fallback) {
    if (!take(key)) return fallback;
    const json& v = j_.at(key);
    if (!v.is_number_unsigned()) throw JsonError(where(key) + ": expected an integer >= 0");
    return v.get<std::uint64_t>();
  }

  bool boolean(const std::string& key, bool fallback) {
    if (!take(key)) return fallback;
    const json& v = j_.at(key);
    if (!v.is_boolean()) throw JsonError(where(key) + ": expected true or false");
    return v.get<bool>();
  }

  std::string string(const std::string& key, std::string fallback) {
    if (!take(key)) return fallback;
    const json& v = j_.at(key);
    if (!v.is_string()) throw JsonError(where(key) + ": expected a string");
    return v.get<std::string>();
  }

  std::vector<double> numbers(const std::string& key, std::vector<double> fallback) {
    if (!take(key)) return fallback;
    const json& v = j_.at(key);
    if (!v.is_array()) throw JsonError(where(key) + ": expected an array of numbers");
    std::vector<double> out;
    for (const auto& e : v) {
      if (!e.is_number()) throw JsonError(where(key) + ": expected an array of numbers");
      out.push_back(e.get<double>());
    }
    return out;
  }

  /// The value of a key of any type (nullptr when absent); the caller checks it.
  const json* value(const std::string& key) {
    if (!take(key)) return nullptr;
    return &j_.at(key);
  }

  const json* object(const std::string& key) { return value(key); }

  void require(const std::string& key) const {
    if (!j_.contains(key)) throw JsonError(where(key) + ": missing");
  }

  std::string where(const std::string& key) const { return path_ + "." + key; }

  // Call once all keys were read: any key left over is unknown.
  void finish() const {
    for (const auto& [key, value] : j_.items()) {
      if (!used_.count(key)) throw JsonError(where(key) + ": unknown key");
    }
  }

 private:
  static double finite_number(const json& v, const std::string& where) {
    if (!v.is_number()) throw JsonError(where + ": expected a number");
    const double d = v.get<double>();
    if (!std::isfinite(d)) throw JsonError(where + ": not a finite number");
    return d;
  }

  static std::string format(double d) {
    std::string s = json(d).dump();
    return s;
  }

  bool take(const std::string& key) {
    if (!j_.contains(key)) return false;
    used_.insert(key);
    return true;
  }

  const json& j_;
  std::string path_;
  std::set<std::string> used_;
};

}  // namespace api::detail
