#pragma once
/// @file
/// calibration.json files, through api's codec (api::calibration_from_json / api::to_json).

#include <filesystem>

#include "api/calibration.hpp"

namespace slam::io {

/// Reads calibration.json. Missing keys keep their defaults (docs/dataset-format.md); invalid
/// JSON, unknown keys and wrong types throw DatasetError naming the file and the key.
api::Calibration read_calibration_json(const std::filesystem::path& path);

/// Writes calibration.json: two-space indented, keys sorted, numbers in nlohmann-json's
/// shortest round-trip form, so equal calibrations give equal bytes.
void write_calibration_json(const std::filesystem::path& path, const api::Calibration& calibration);

}  // namespace slam::io
