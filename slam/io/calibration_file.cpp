#include "slam/io/calibration_file.hpp"

#include <fstream>
#include <nlohmann/json.hpp>

#include "api/json.hpp"
#include "file_util.hpp"
#include "slam/io/text_table.hpp"

namespace slam::io {

api::Calibration read_calibration_json(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw DatasetError(path.string() + ": cannot open file");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw DatasetError(path.string() + ": invalid JSON: " + e.what());
  }
  try {
    return api::calibration_from_json(j);
  } catch (const api::JsonError& e) {
    throw DatasetError(path.string() + ": " + e.what());
  }
}

void write_calibration_json(const std::filesystem::path& path,
                            const api::Calibration& calibration) {
  detail::write_text_file(path, api::to_json(calibration).dump(2) + "\n");
}

}  // namespace slam::io
