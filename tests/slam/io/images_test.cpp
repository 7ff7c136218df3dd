#include "slam/io/images.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "slam/io/text_table.hpp"
#include "test_util.hpp"

namespace slam::io {
namespace {

using testing::expect_error_containing;

std::uint16_t u16_at(const api::Image& image, int row, int col) {
  std::uint16_t v = 0;
  std::memcpy(&v, image.data->data() + row * image.step + col * 2, 2);
  return v;
}

TEST(IoImages, DepthPngReadsAs16BitUnitsOf1Over5000Metres) {
  const testing::TempDir dir;
  cv::Mat depth(2, 3, CV_16UC1, cv::Scalar(0));
  depth.at<std::uint16_t>(0, 1) = 5000;   // 1 m
  depth.at<std::uint16_t>(1, 2) = 12345;  // 2.469 m
  const auto path = dir / "depth.png";
  ASSERT_TRUE(cv::imwrite(path.string(), depth));

  const api::Image image = read_depth_png(path);
  EXPECT_EQ(image.format, api::PixelFormat::kDepthU16);
  EXPECT_EQ(image.width, 3);
  EXPECT_EQ(image.height, 2);
  EXPECT_EQ(image.step, 6u);
  EXPECT_EQ(image.depth_scale, 5000.0);
  EXPECT_EQ(u16_at(image, 0, 0), 0);
  EXPECT_DOUBLE_EQ(u16_at(image, 0, 1) / image.depth_scale, 1.0);
  EXPECT_DOUBLE_EQ(u16_at(image, 1, 2) / image.depth_scale, 2.469);
}

TEST(IoImages, EightBitDepthPngIsRejectedNamingFileAndType) {
  const testing::TempDir dir;
  const auto path = dir / "depth8.png";
  ASSERT_TRUE(cv::imwrite(path.string(), cv::Mat(2, 2, CV_8UC1, cv::Scalar(7))));
  expect_error_containing([&] { read_depth_png(path); }, "depth8.png: depth image must be 16-bit");
  expect_error_containing([&] { read_depth_png(path); }, "found CV_8UC1");
}

TEST(IoImages, MissingOrUndecodableImageIsAnError) {
  const testing::TempDir dir;
  expect_error_containing([&] { read_color_image(dir / "none.png"); },
                          "none.png: image file does not exist");
  testing::write_text(dir / "junk.png", "not a png");
  expect_error_containing([&] { read_color_image(dir / "junk.png"); }, "cannot decode image");
}

TEST(IoImages, ColorComesBackAsBgrAndGrayAsMono) {
  const testing::TempDir dir;
  cv::Mat bgr(1, 2, CV_8UC3, cv::Scalar(1, 2, 3));
  ASSERT_TRUE(cv::imwrite((dir / "c.png").string(), bgr));
  const api::Image color = read_color_image(dir / "c.png");
  EXPECT_EQ(color.format, api::PixelFormat::kBgr8);
  EXPECT_EQ((*color.data)[0], 1);
  EXPECT_EQ((*color.data)[2], 3);
  ASSERT_TRUE(cv::imwrite((dir / "g.png").string(), cv::Mat(1, 2, CV_8UC1, cv::Scalar(9))));
  EXPECT_EQ(read_color_image(dir / "g.png").format, api::PixelFormat::kMono8);
  ASSERT_TRUE(cv::imwrite((dir / "d.png").string(), cv::Mat(1, 2, CV_16UC1, cv::Scalar(9))));
  expect_error_containing([&] { read_color_image(dir / "d.png"); }, "found CV_16UC1");
}

TEST(IoImages, WritesRgbAsNormalColorAndDepthFloatAsUnits) {
  const testing::TempDir dir;
  api::Image rgb;
  rgb.width = 1;
  rgb.height = 1;
  rgb.format = api::PixelFormat::kRgb8;
  rgb.step = 3;
  rgb.data = std::make_shared<std::vector<std::uint8_t>>(std::vector<std::uint8_t>{10, 20, 30});
  write_color_png(dir / "rgb.png", rgb);
  const api::Image back = read_color_image(dir / "rgb.png");
  EXPECT_EQ(*back.data, (std::vector<std::uint8_t>{30, 20, 10}));  // B G R

  api::Image metres;
  metres.width = 4;
  metres.height = 1;
  metres.format = api::PixelFormat::kDepthF32;
  metres.step = 16;
  const float values[4] = {1.0f, -1.0f, std::numeric_limits<float>::quiet_NaN(), 20.0f};
  auto bytes = std::make_shared<std::vector<std::uint8_t>>(16);
  std::memcpy(bytes->data(), values, 16);
  metres.data = bytes;
  write_depth_png(dir / "d.png", metres);
  const api::Image depth = read_depth_png(dir / "d.png");
  EXPECT_EQ(u16_at(depth, 0, 0), 5000);
  EXPECT_EQ(u16_at(depth, 0, 1), 0);  // no depth
  EXPECT_EQ(u16_at(depth, 0, 2), 0);  // no depth
  EXPECT_EQ(u16_at(depth, 0, 3), 0);  // beyond 65535 / 5000 m: no depth, not a clipped value

  expect_error_containing([&] { write_depth_png(dir / "x.png", depth, 1000.0); }, "depth_scale");
  expect_error_containing([&] { write_color_png(dir / "x.png", depth); }, "not depth");
}

}  // namespace
}  // namespace slam::io
