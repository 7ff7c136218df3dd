#include "slam/io/images.hpp"

#include <cmath>
#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "slam/io/text_table.hpp"

namespace slam::io {
namespace {

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& message) {
  throw DatasetError(path.string() + ": " + message);
}

cv::Mat load(const std::filesystem::path& path) {
  if (!std::filesystem::is_regular_file(path)) fail(path, "image file does not exist");
  cv::Mat m;
  try {
    m = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    fail(path, std::string("cannot decode image: ") + e.what());
  }
  if (m.empty()) fail(path, "cannot decode image");
  return m;
}

api::Image to_image(const cv::Mat& m, api::PixelFormat format) {
  api::Image image;
  image.width = m.cols;
  image.height = m.rows;
  image.format = format;
  image.step = static_cast<std::size_t>(m.cols) * m.elemSize();
  auto data = std::make_shared<std::vector<std::uint8_t>>(image.step * m.rows);
  for (int r = 0; r < m.rows; ++r) {
    std::memcpy(data->data() + r * image.step, m.ptr(r), image.step);
  }
  image.data = std::move(data);
  return image;
}

// A cv::Mat header over the image's buffer (no copy); checks the buffer is consistent.
cv::Mat view(const std::filesystem::path& path, const api::Image& image, int cv_type) {
  const std::size_t row = static_cast<std::size_t>(image.width) * bytes_per_pixel(image.format);
  if (image.empty() || image.step < row || image.data->size() < image.step * image.height) {
    fail(path, "cannot write an empty or inconsistent image buffer");
  }
  return cv::Mat(image.height, image.width, cv_type, const_cast<std::uint8_t*>(image.data->data()),
                 image.step);
}

void write(const std::filesystem::path& path, const cv::Mat& m) {
  // Fixed parameters: the same pixels give the same bytes. Level 1 with run-length matching
  // encodes a noisy 640 x 480 frame in about half the time of level 3, for ~10% more bytes.
  const std::vector<int> params = {cv::IMWRITE_PNG_COMPRESSION, 1, cv::IMWRITE_PNG_STRATEGY,
                                   cv::IMWRITE_PNG_STRATEGY_RLE};
  bool ok = false;
  try {
    ok = cv::imwrite(path.string(), m, params);
  } catch (const cv::Exception& e) {
    fail(path, std::string("cannot write PNG: ") + e.what());
  }
  if (!ok) fail(path, "cannot write PNG");
}

}  // namespace

api::Image read_color_image(const std::filesystem::path& path) {
  const cv::Mat m = load(path);
  if (m.type() == CV_8UC3) return to_image(m, api::PixelFormat::kBgr8);
  if (m.type() == CV_8UC1) return to_image(m, api::PixelFormat::kMono8);
  fail(path, "colour image must be 8-bit with 1 or 3 channels (CV_8UC1 or CV_8UC3), found " +
                 cv::typeToString(m.type()));
}

api::Image read_depth_png(const std::filesystem::path& path, double depth_scale) {
  if (!(depth_scale > 0.0)) fail(path, "depth_scale must be > 0");
  const cv::Mat m = load(path);
  if (m.type() != CV_16UC1) {
    fail(path, "depth image must be 16-bit single channel (CV_16UC1), found " +
                   cv::typeToString(m.type()));
  }
  api::Image image = to_image(m, api::PixelFormat::kDepthU16);
  image.depth_scale = depth_scale;
  return image;
}

void write_color_png(const std::filesystem::path& path, const api::Image& image) {
  switch (image.format) {
    case api::PixelFormat::kBgr8:
      return write(path, view(path, image, CV_8UC3));
    case api::PixelFormat::kMono8:
      return write(path, view(path, image, CV_8UC1));
    case api::PixelFormat::kRgb8: {
      const cv::Mat rgb = view(path, image, CV_8UC3);
      cv::Mat bgr(rgb.rows, rgb.cols, CV_8UC3);
      for (int r = 0; r < rgb.rows; ++r) {
        for (int c = 0; c < rgb.cols; ++c) {
          const auto& p = rgb.at<cv::Vec3b>(r, c);
          bgr.at<cv::Vec3b>(r, c) = cv::Vec3b(p[2], p[1], p[0]);
        }
      }
      return write(path, bgr);
    }
    case api::PixelFormat::kDepthU16:
    case api::PixelFormat::kDepthF32:
      break;
  }
  fail(path, "write_color_png takes kBgr8, kRgb8 or kMono8 images, not depth");
}

void write_depth_png(const std::filesystem::path& path, const api::Image& image,
                     double depth_scale) {
  if (!(depth_scale > 0.0)) fail(path, "depth_scale must be > 0");
  if (image.format == api::PixelFormat::kDepthU16) {
    if (image.depth_scale != depth_scale) {
      fail(path, "depth image has depth_scale " + std::to_string(image.depth_scale) +
                     ", the file is to have " + std::to_string(depth_scale));
    }
    return write(path, view(path, image, CV_16UC1));
  }
  if (image.format != api::PixelFormat::kDepthF32) {
    fail(path, "write_depth_png takes kDepthU16 or kDepthF32 images");
  }
  const cv::Mat metres = view(path, image, CV_32FC1);
  cv::Mat units(metres.rows, metres.cols, CV_16UC1);
  for (int r = 0; r < metres.rows; ++r) {
    for (int c = 0; c < metres.cols; ++c) {
      const double v = std::round(static_cast<double>(metres.at<float>(r, c)) * depth_scale);
      units.at<std::uint16_t>(r, c) =
          std::isfinite(v) && v > 0.0 && v <= 65535.0 ? static_cast<std::uint16_t>(v) : 0;
    }
  }
  write(path, units);
}

}  // namespace slam::io
