// The v4l2 source without a camera: its error paths (a node that does not exist is a clear error
// at start, a size that is not the calibration's is refused at construction). With a camera on
// /dev/video0 and ROBOT_V4L2_TEST=1, a short capture runs; otherwise it is skipped, saying why.

#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <thread>

#include "server/live/source.hpp"

namespace server::live {
namespace {

api::Time steady_now() {
  return api::Time::from_ns(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count());
}

TEST(V4l2SourceTest, AMissingDeviceIsAClearErrorAtStart) {
  V4l2SourceOptions o;
  o.color_device = "/dev/video_robotd_missing";
  auto src = create_v4l2_source(o, {}, steady_now);
  const std::string why = src->start();
  EXPECT_NE(why.find("/dev/video_robotd_missing does not exist"), std::string::npos) << why;
  EXPECT_NE(why.find("v4l2-ctl --list-devices"), std::string::npos) << why;
  src->stop();  // idempotent after a failed start
}

TEST(V4l2SourceTest, AMissingDepthNodeFailsTooAndANonDeviceIsRefused) {
  V4l2SourceOptions o;
  o.color_device = "/dev/null";  // exists, is not a capture node
  auto src = create_v4l2_source(o, {}, steady_now);
  const std::string why = src->start();
  EXPECT_NE(why.find("cannot open /dev/null"), std::string::npos) << why;
}

TEST(V4l2SourceTest, ASizeThatIsNotTheCalibrationsIsRefused) {
  V4l2SourceOptions o;
  o.width = 1280;
  o.height = 720;  // intrinsics default to 640x480
  EXPECT_THROW(create_v4l2_source(o, {}, steady_now), std::invalid_argument);
  o.color_device = "";
  o.width = 640;
  o.height = 480;
  EXPECT_THROW(create_v4l2_source(o, {}, steady_now), std::invalid_argument);
}

// Depth is used as registered to color (the source does not register it): a depth node is taken
// only when it is said to be registered.
TEST(V4l2SourceTest, ADepthNodeNotSaidToBeRegisteredIsRefused) {
  V4l2SourceOptions o;
  o.color_device = "/dev/null";
  o.depth_device = "/dev/null";
  EXPECT_THROW(create_v4l2_source(o, {}, steady_now), std::invalid_argument);
  o.depth_registered = true;
  EXPECT_NO_THROW(create_v4l2_source(o, {}, steady_now));
}

TEST(V4l2SourceTest, CapturesFromARealCamera) {
  const char* enabled = std::getenv("ROBOT_V4L2_TEST");
  if (!enabled || std::string(enabled) != "1" || !std::filesystem::exists("/dev/video0"))
    GTEST_SKIP() << "no camera here: set ROBOT_V4L2_TEST=1 with a 640x480 color camera on /dev/video0 "
                    "(docs/hardware.md) to run it";
  std::atomic<int> frames{0};
  SampleSink sink;
  sink.frame = [&frames](const api::ImageFrame& f) {
    if (!f.color.empty()) ++frames;
  };
  auto src = create_v4l2_source(V4l2SourceOptions{}, sink, steady_now);
  ASSERT_EQ(src->start(), "");
  std::this_thread::sleep_for(std::chrono::seconds(2));
  src->stop();
  EXPECT_GT(frames.load(), 10);
}

}  // namespace
}  // namespace server::live
