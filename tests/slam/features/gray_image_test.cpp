#include "slam/features/gray_image.hpp"

#include <gtest/gtest.h>

#include <memory>
#include <stdexcept>

namespace slam::features {
namespace {

api::Image make_image(int w, int h, api::PixelFormat f, std::size_t step,
                      std::vector<std::uint8_t> bytes) {
  api::Image im;
  im.width = w;
  im.height = h;
  im.format = f;
  im.step = step;
  im.data = std::make_shared<const std::vector<std::uint8_t>>(std::move(bytes));
  return im;
}

TEST(ToGray, RgbAndBgrGiveBt601Luma) {
  // Pure red, green, blue and white pixels.
  const std::vector<std::uint8_t> rgb = {255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255};
  const GrayImage g = to_gray(make_image(4, 1, api::PixelFormat::kRgb8, 12, rgb));
  ASSERT_EQ(g.width, 4);
  ASSERT_EQ(g.height, 1);
  EXPECT_NEAR(g.at(0, 0), 76, 1);   // 0.299 * 255
  EXPECT_NEAR(g.at(1, 0), 150, 1);  // 0.587 * 255
  EXPECT_NEAR(g.at(2, 0), 29, 1);   // 0.114 * 255
  EXPECT_EQ(g.at(3, 0), 255);
  // The same bytes read as BGR swap red and blue.
  const GrayImage b = to_gray(make_image(4, 1, api::PixelFormat::kBgr8, 12, rgb));
  EXPECT_NEAR(b.at(0, 0), 29, 1);
  EXPECT_NEAR(b.at(2, 0), 76, 1);
}

TEST(ToGray, Mono8WithRowPaddingIsCopiedRowByRow) {
  // 3x2 image with a step of 5 bytes (2 bytes of padding per row).
  const std::vector<std::uint8_t> bytes = {1, 2, 3, 99, 99, 4, 5, 6, 99, 99};
  GrayImage g;
  g.pixels.assign(100, 7);  // a reused buffer is resized
  to_gray(make_image(3, 2, api::PixelFormat::kMono8, 5, bytes), &g);
  EXPECT_EQ(g.pixels, (std::vector<std::uint8_t>{1, 2, 3, 4, 5, 6}));
}

TEST(ToGray, BadInputThrowsClearErrors) {
  EXPECT_THROW(to_gray(api::Image{}), std::invalid_argument);
  EXPECT_THROW(
      to_gray(make_image(2, 2, api::PixelFormat::kDepthU16, 4, std::vector<std::uint8_t>(8))),
      std::invalid_argument);
  // Buffer too small for the size.
  EXPECT_THROW(
      to_gray(make_image(4, 4, api::PixelFormat::kRgb8, 12, std::vector<std::uint8_t>(20))),
      std::invalid_argument);
  // Step smaller than a row.
  EXPECT_THROW(to_gray(make_image(4, 1, api::PixelFormat::kRgb8, 6, std::vector<std::uint8_t>(12))),
               std::invalid_argument);
}

}  // namespace
}  // namespace slam::features
