// sensor_msgs/Image -> api::Image: each encoding the ros2 source takes, padded rows, and every
// reason an image is refused (wrong encoding for the stream, big-endian depth, inconsistent sizes).

#include <gtest/gtest.h>

#include <cstring>
#include <vector>

#include "server/live/image_encoding.hpp"

namespace server::live {
namespace {

RawImage raw(std::uint32_t w, std::uint32_t h, const char* enc, std::uint32_t step, const std::vector<std::uint8_t>& d) {
  RawImage r;
  r.width = w;
  r.height = h;
  r.encoding = enc;
  r.step = step;
  r.data = d.data();
  r.size = d.size();
  return r;
}

TEST(ImageEncodingTest, ColorEncodingsKeepTheirChannelOrderWithOneCopy) {
  std::vector<std::uint8_t> px(4 * 2 * 3);
  for (std::size_t i = 0; i < px.size(); ++i) px[i] = static_cast<std::uint8_t>(i);
  for (const auto& [enc, fmt] : {std::pair{"rgb8", api::PixelFormat::kRgb8}, std::pair{"bgr8", api::PixelFormat::kBgr8}}) {
    const ConvertedImage c = convert_image(raw(4, 2, enc, 12, px), ImageRole::kColor);
    ASSERT_TRUE(c.image) << enc;
    EXPECT_EQ(c.image->format, fmt);
    EXPECT_EQ(c.image->width, 4);
    EXPECT_EQ(c.image->height, 2);
    EXPECT_EQ(c.image->step, 12u);
    EXPECT_EQ(*c.image->data, px);
    EXPECT_NE(c.image->data->data(), px.data());  // copied once, owned by the image
    EXPECT_EQ(copied_bytes(*c.image), px.size());
  }
  std::vector<std::uint8_t> mono(8, 7);
  const ConvertedImage m = convert_image(raw(4, 2, "mono8", 4, mono), ImageRole::kColor);
  ASSERT_TRUE(m.image);
  EXPECT_EQ(m.image->format, api::PixelFormat::kMono8);
}

TEST(ImageEncodingTest, Depth16UC1IsMillimetresAnd32FC1IsMetres) {
  std::vector<std::uint8_t> d16(3 * 2 * 2);
  const std::uint16_t mm = 1234;
  std::memcpy(d16.data(), &mm, 2);
  const ConvertedImage a = convert_image(raw(3, 2, "16UC1", 6, d16), ImageRole::kDepth);
  ASSERT_TRUE(a.image);
  EXPECT_EQ(a.image->format, api::PixelFormat::kDepthU16);
  EXPECT_DOUBLE_EQ(a.image->depth_scale, 1000.0);  // 1234 -> 1.234 m
  std::uint16_t back = 0;
  std::memcpy(&back, a.image->data->data(), 2);
  EXPECT_EQ(back, mm);

  std::vector<std::uint8_t> d32(3 * 2 * 4);
  const float m = 2.5f;
  std::memcpy(d32.data() + 4, &m, 4);
  const ConvertedImage b = convert_image(raw(3, 2, "32FC1", 12, d32), ImageRole::kDepth);
  ASSERT_TRUE(b.image);
  EXPECT_EQ(b.image->format, api::PixelFormat::kDepthF32);
  float f = 0;
  std::memcpy(&f, b.image->data->data() + 4, 4);
  EXPECT_EQ(f, 2.5f);
}

TEST(ImageEncodingTest, PaddedRowsArePacked) {
  // 2x2 rgb8 with a step of 8 (2 bytes of padding a row).
  std::vector<std::uint8_t> px = {1, 2, 3, 4, 5, 6, 99, 99, 7, 8, 9, 10, 11, 12, 99, 99};
  const ConvertedImage c = convert_image(raw(2, 2, "rgb8", 8, px), ImageRole::kColor);
  ASSERT_TRUE(c.image);
  EXPECT_EQ(c.image->step, 6u);
  EXPECT_EQ(*c.image->data, (std::vector<std::uint8_t>{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12}));
}

TEST(ImageEncodingTest, WrongEncodingsAreRefused) {
  std::vector<std::uint8_t> px(64, 0);
  EXPECT_EQ(convert_image(raw(2, 2, "16UC1", 4, px), ImageRole::kColor).reason, Reason::kEncoding);
  EXPECT_EQ(convert_image(raw(2, 2, "rgb8", 6, px), ImageRole::kDepth).reason, Reason::kEncoding);
  EXPECT_EQ(convert_image(raw(2, 2, "yuv422", 4, px), ImageRole::kColor).reason, Reason::kEncoding);
  EXPECT_EQ(convert_image(raw(2, 2, "", 4, px), ImageRole::kColor).reason, Reason::kEncoding);
  EXPECT_FALSE(convert_image(raw(2, 2, "bayer_rggb8", 2, px), ImageRole::kColor).image);
  RawImage be = raw(2, 2, "16UC1", 4, px);
  be.big_endian = true;
  EXPECT_EQ(convert_image(be, ImageRole::kDepth).reason, Reason::kEncoding);
}

TEST(ImageEncodingTest, InconsistentSizesAreRefused) {
  std::vector<std::uint8_t> px(12, 0);
  EXPECT_EQ(convert_image(raw(0, 2, "rgb8", 6, px), ImageRole::kColor).reason, Reason::kSize);
  EXPECT_EQ(convert_image(raw(2, 2, "rgb8", 5, px), ImageRole::kColor).reason, Reason::kSize);   // step < row
  EXPECT_EQ(convert_image(raw(2, 3, "rgb8", 6, px), ImageRole::kColor).reason, Reason::kSize);   // data short
  EXPECT_EQ(convert_image(raw(9000, 1, "mono8", 9000, std::vector<std::uint8_t>(9000)), ImageRole::kColor).reason,
            Reason::kSize);
  RawImage none = raw(2, 2, "rgb8", 6, px);
  none.data = nullptr;
  EXPECT_EQ(convert_image(none, ImageRole::kColor).reason, Reason::kSize);
}

}  // namespace
}  // namespace server::live
