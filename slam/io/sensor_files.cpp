#include "slam/io/sensor_files.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <utility>

#include "file_util.hpp"

namespace slam::io {
namespace {

Eigen::Vector3d vector3(const TextTable& row, std::size_t first) {
  return {row.number(first), row.number(first + 1), row.number(first + 2)};
}

}  // namespace

ImuReader::ImuReader(std::filesystem::path path, StampUnit unit) : table_(std::move(path), unit) {}

std::optional<api::ImuSample> ImuReader::next() {
  if (!table_.next()) return std::nullopt;
  const TextTable& row = table_.row();
  row.expect_fields(7, 7);
  api::ImuSample s;
  s.t = table_.stamp();
  s.gyro_radps = vector3(row, 1);
  s.accel_mps2 = vector3(row, 4);
  return s;
}

WheelReader::WheelReader(std::filesystem::path path, WheelReaderOptions options)
    : table_(std::move(path), StampUnit::kSeconds), options_(options) {
  if (options_.encoder_ticks_per_rev && !(*options_.encoder_ticks_per_rev > 0.0)) {
    throw DatasetError(table_.report().path.string() + ": encoder_ticks_per_rev must be > 0");
  }
}

std::optional<api::WheelSample> WheelReader::next() {
  if (!table_.next()) return std::nullopt;
  const TextTable& row = table_.row();
  row.expect_fields(3, 3);
  api::WheelSample s;
  s.t = table_.stamp();
  double left = row.number(1);
  double right = row.number(2);
  if (options_.encoder_ticks_per_rev) {
    for (std::size_t i : {1, 2}) {
      const double v = row.number(i);
      if (v != std::round(v)) {
        row.fail("field " + std::to_string(i + 1) + " is not an integer tick count: '" +
                 std::string(row.field(i)) +
                 "' (calibration.json sets encoder_ticks_per_rev, so wheels.txt holds ticks)");
      }
    }
    const double rad_per_tick = 2.0 * std::numbers::pi / *options_.encoder_ticks_per_rev;
    left *= rad_per_tick;
    right *= rad_per_tick;
  }
  s.left_rad = left;
  s.right_rad = right;
  return s;
}

ImageListReader::ImageListReader(std::filesystem::path index, std::filesystem::path image_dir,
                                 ImageListOptions options)
    : table_(std::move(index), options.unit), image_dir_(std::move(image_dir)), options_(options) {}

std::optional<ImageEntry> ImageListReader::next() {
  while (table_.next()) {
    const TextTable& row = table_.row();
    row.expect_fields(2, 2);
    ImageEntry e{table_.stamp(), image_dir_ / std::string(row.field(1))};
    if (std::filesystem::is_regular_file(e.file)) return e;
    if (!options_.skip_missing_files) row.fail("image file " + e.file.string() + " does not exist");
    ++missing_;
  }
  return std::nullopt;
}

StreamReport ImageListReader::report() const {
  StreamReport r = table_.report();
  r.samples -= missing_;
  r.missing_files = missing_;
  return r;
}

AccelerometerReader::AccelerometerReader(std::filesystem::path path)
    : table_(std::move(path), StampUnit::kSeconds) {}

std::optional<AccelerometerSample> AccelerometerReader::next() {
  if (!table_.next()) return std::nullopt;
  table_.row().expect_fields(4, 4);
  return AccelerometerSample{table_.stamp(), vector3(table_.row(), 1)};
}

std::vector<api::SlipInterval> read_slip_intervals(const std::filesystem::path& path) {
  TextTable table(path);
  std::vector<api::SlipInterval> out;
  while (table.next()) {
    table.expect_fields(3, 3);
    api::SlipInterval s;
    s.t_start = table.seconds(0);
    s.t_end = table.seconds(1);
    if (s.t_end < s.t_start) table.fail("t_end is before t_start");
    const std::string_view wheel = table.field(2);
    if (wheel == "left") {
      s.wheel = api::SlipInterval::Wheel::kLeft;
    } else if (wheel == "right") {
      s.wheel = api::SlipInterval::Wheel::kRight;
    } else if (wheel == "both") {
      s.wheel = api::SlipInterval::Wheel::kBoth;
    } else {
      table.fail("wheel must be left, right or both, found '" + std::string(wheel) + "'");
    }
    out.push_back(s);
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const auto& a, const auto& b) { return a.t_start < b.t_start; });
  return out;
}

std::string to_string(api::SlipInterval::Wheel wheel) {
  switch (wheel) {
    case api::SlipInterval::Wheel::kLeft:
      return "left";
    case api::SlipInterval::Wheel::kRight:
      return "right";
    case api::SlipInterval::Wheel::kBoth:
      return "both";
  }
  return "both";
}

std::string format_imu_line(const api::ImuSample& s) {
  std::string line = s.t.to_string();
  for (int i = 0; i < 3; ++i) line += ' ' + detail::format_number(s.gyro_radps[i], "gyro value");
  for (int i = 0; i < 3; ++i) line += ' ' + detail::format_number(s.accel_mps2[i], "accel value");
  return line;
}

std::string format_wheel_line(const api::WheelSample& s,
                              std::optional<double> encoder_ticks_per_rev) {
  double left = s.left_rad;
  double right = s.right_rad;
  if (encoder_ticks_per_rev) {
    if (!(*encoder_ticks_per_rev > 0.0)) throw DatasetError("encoder_ticks_per_rev must be > 0");
    const double ticks_per_rad = *encoder_ticks_per_rev / (2.0 * std::numbers::pi);
    left = std::round(left * ticks_per_rad) + 0.0;  // + 0.0 turns -0 into 0
    right = std::round(right * ticks_per_rad) + 0.0;
  }
  return s.t.to_string() + ' ' + detail::format_number(left, "wheel angle") + ' ' +
         detail::format_number(right, "wheel angle");
}

std::string format_slip_line(const api::SlipInterval& s) {
  return s.t_start.to_string() + ' ' + s.t_end.to_string() + ' ' + to_string(s.wheel);
}

std::string format_image_index_line(api::Time t, const std::string& name) {
  return t.to_string() + ' ' + name;
}

}  // namespace slam::io
