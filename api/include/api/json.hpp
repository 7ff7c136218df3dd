#pragma once
/// @file
/// JSON codecs of the api structs (nlohmann-json). Decoding is strict: unknown keys and wrong
/// types throw api::JsonError naming the key path.

#include <nlohmann/json_fwd.hpp>
#include <stdexcept>
#include <string>

#include "api/calibration.hpp"

namespace api {

/// A JSON document that does not match its schema; what() names the offending key.
class JsonError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

nlohmann::json to_json(const Calibration& calibration);
/// Missing keys keep their defaults; unknown keys and wrong types throw JsonError.
Calibration calibration_from_json(const nlohmann::json& j);

}  // namespace api
