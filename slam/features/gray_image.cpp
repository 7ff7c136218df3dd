#include "slam/features/gray_image.hpp"

#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

namespace slam::features {

void to_gray(const api::Image& image, GrayImage* out) {
  if (out == nullptr) throw std::invalid_argument("to_gray: null output");
  if (image.empty()) throw std::invalid_argument("to_gray: empty image");
  int channels = 0;
  switch (image.format) {
    case api::PixelFormat::kMono8:
      channels = 1;
      break;
    case api::PixelFormat::kRgb8:
    case api::PixelFormat::kBgr8:
      channels = 3;
      break;
    default:
      throw std::invalid_argument("to_gray: not a color or mono8 image (a depth format)");
  }
  const std::size_t row_bytes = static_cast<std::size_t>(image.width) * channels;
  const std::size_t step = image.step == 0 ? row_bytes : image.step;
  if (step < row_bytes) {
    throw std::invalid_argument("to_gray: step " + std::to_string(step) + " < width * " +
                                std::to_string(channels));
  }
  const std::size_t needed = step * static_cast<std::size_t>(image.height - 1) + row_bytes;
  if (image.data->size() < needed) {
    throw std::invalid_argument("to_gray: buffer of " + std::to_string(image.data->size()) +
                                " bytes, " + std::to_string(needed) + " needed");
  }
  out->width = image.width;
  out->height = image.height;
  out->pixels.resize(static_cast<std::size_t>(image.width) * image.height);
  // OpenCV only reads from `src`; the const_cast is for its Mat constructor.
  auto* src_data = const_cast<std::uint8_t*>(image.data->data());
  if (channels == 1) {
    for (int y = 0; y < image.height; ++y) {
      std::memcpy(out->pixels.data() + static_cast<std::size_t>(y) * image.width,
                  src_data + step * y, row_bytes);
    }
    return;
  }
  const cv::Mat src(image.height, image.width, CV_8UC3, src_data, step);
  cv::Mat dst(image.height, image.width, CV_8UC1, out->pixels.data());
  cv::cvtColor(src, dst,
               image.format == api::PixelFormat::kRgb8 ? cv::COLOR_RGB2GRAY : cv::COLOR_BGR2GRAY);
}

GrayImage to_gray(const api::Image& image) {
  GrayImage out;
  to_gray(image, &out);
  return out;
}

}  // namespace slam::features
