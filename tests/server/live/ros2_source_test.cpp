// The ros2 source over real Cyclone participants on loopback (server/dds/cyclonedds-loopback.xml,
// a domain id of this process's own): the RealSense driver's topics in, api samples out on
// robotd's clock; bad input rejected with its reason counted and never delivered; a flood bounded.

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <thread>
#include <vector>

#include "../dds/dds_test_util.hpp"
#include "server/live/detail/sensor_publisher.hpp"
#include "server/live/source.hpp"

namespace server::live {
namespace {

using namespace std::chrono_literals;
namespace dds = server::dds::detail;
using dds_test::test_domain;
using dds_test::unique_name;

template <class Pred>
bool eventually(Pred&& pred, std::chrono::milliseconds timeout = 5000ms) {
  return dds_test::wait_until(std::forward<Pred>(pred), timeout);
}

api::Time steady_now() {
  return api::Time::from_ns(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count());
}
std::int64_t unix_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
}

struct Collected {
  std::mutex m;
  std::vector<api::ImageFrame> frames;
  std::vector<api::ImuSample> imu;
  std::vector<api::WheelSample> wheels;
  std::vector<api::CameraIntrinsics> intrinsics;
  std::size_t frames_before_intrinsics = 0;
  SampleSink sink() {
    SampleSink s;
    s.frame = [this](const api::ImageFrame& f) {
      std::lock_guard l(m);
      if (intrinsics.empty()) ++frames_before_intrinsics;
      frames.push_back(f);
    };
    s.imu = [this](const api::ImuSample& x) {
      std::lock_guard l(m);
      imu.push_back(x);
    };
    s.wheels = [this](const api::WheelSample& w) {
      std::lock_guard l(m);
      wheels.push_back(w);
    };
    s.intrinsics = [this](const api::CameraIntrinsics& k) {
      std::lock_guard l(m);
      intrinsics.push_back(k);
    };
    return s;
  }
  std::size_t n_frames() {
    std::lock_guard l(m);
    return frames.size();
  }
};

api::CameraIntrinsics small_camera() {
  api::CameraIntrinsics k;
  k.width = 8;
  k.height = 6;
  k.fx = k.fy = 10.0;
  k.cx = 3.5;
  k.cy = 2.5;
  return k;
}

api::Image solid(int w, int h, api::PixelFormat f, std::uint8_t v, double depth_scale = 5000.0) {
  api::Image i;
  i.width = w;
  i.height = h;
  i.format = f;
  i.depth_scale = depth_scale;
  i.step = static_cast<std::size_t>(w * api::bytes_per_pixel(f));
  i.data = std::make_shared<const std::vector<std::uint8_t>>(i.step * static_cast<std::size_t>(h), v);
  return i;
}

class Ros2SourceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dds_test::use_loopback();
  }

  Ros2SourceOptions source_options(int k) {
    Ros2SourceOptions o;
    o.domain_id = test_domain(k);
    o.ros_namespace = name_;
    for (std::string* t : {&o.color_topic, &o.depth_topic, &o.camera_info_topic, &o.imu_topic, &o.wheels_topic})
      *t = t->substr(1);  // relative: under /<name>/
    o.reliable = true;
    return o;
  }
  detail::SensorPublisherOptions publisher_options(int k) {
    detail::SensorPublisherOptions o;
    o.domain_id = test_domain(k);
    o.ros_namespace = name_;
    for (std::string* t : {&o.color_topic, &o.depth_topic, &o.camera_info_topic, &o.imu_topic, &o.wheels_topic})
      *t = t->substr(1);
    return o;
  }
  std::string name_ = unique_name("live");
};

TEST_F(Ros2SourceTest, TopicNamesMapToDdsNames) {
  EXPECT_EQ(dds_topic_name("/camera/color/image_raw", "robot"), "rt/camera/color/image_raw");
  EXPECT_EQ(dds_topic_name("camera/imu", "bot1"), "rt/bot1/camera/imu");
  EXPECT_THROW(dds_topic_name("/camera//imu", "r"), std::invalid_argument);
  EXPECT_THROW(dds_topic_name("/camera/9imu", "r"), std::invalid_argument);
  EXPECT_THROW(dds_topic_name("/camera/imu-raw", "r"), std::invalid_argument);
  EXPECT_THROW(dds_topic_name("", "r"), std::invalid_argument);
}

TEST_F(Ros2SourceTest, FramesImuAndWheelsArriveOnRobotdsClock) {
  Collected got;
  auto src = create_ros2_source(source_options(1), got.sink(), steady_now);
  ASSERT_EQ(src->start(), "");
  detail::SensorPublisher pub(publisher_options(1));
  ASSERT_TRUE(pub.wait_for_subscriber(5.0));
  std::this_thread::sleep_for(300ms);  // the other four readers match too

  const api::CameraIntrinsics k = small_camera();
  api::ImageFrame f;
  f.color = solid(8, 6, api::PixelFormat::kBgr8, 40);
  f.depth = solid(8, 6, api::PixelFormat::kDepthU16, 0);  // 0: no depth
  const std::int64_t t0 = unix_now_ns();
  for (int i = 0; i < 5; ++i) {
    ASSERT_TRUE(pub.publish_frame(f, k, t0 + i * 33'000'000));
    api::ImuSample s;
    s.gyro_radps = {0.1, 0.2, 0.3};
    s.accel_mps2 = {0.0, 0.0, 9.81};
    ASSERT_TRUE(pub.publish_imu(s, t0 + i * 33'000'000 + 1'000'000));
    ASSERT_TRUE(pub.publish_wheels(api::WheelSample{{}, 0.5 * i, -0.5 * i}, t0 + i * 33'000'000 + 2'000'000));
    std::this_thread::sleep_for(33ms);
  }
  ASSERT_TRUE(eventually([&] { return got.n_frames() == 5; }));
  ASSERT_TRUE(eventually([&] {
    std::lock_guard l(got.m);
    return got.imu.size() == 5 && got.wheels.size() == 5;
  }));
  std::lock_guard l(got.m);
  ASSERT_EQ(got.intrinsics.size(), 1u);  // once: the same CameraInfo with every frame
  EXPECT_EQ(got.frames_before_intrinsics, 0u);
  EXPECT_EQ(got.intrinsics[0].width, 8);
  EXPECT_DOUBLE_EQ(got.intrinsics[0].fx, 10.0);
  EXPECT_TRUE(got.intrinsics[0].distortion.empty());  // all-zero plumb bob: none
  const api::ImageFrame& a = got.frames[0];
  EXPECT_EQ(a.color.format, api::PixelFormat::kBgr8);
  EXPECT_EQ((*a.color.data)[0], 40);
  EXPECT_EQ(a.depth.format, api::PixelFormat::kDepthU16);
  EXPECT_DOUBLE_EQ(a.depth.depth_scale, 1000.0);
  // The spacing kept up to the offset's moves (it follows the fastest delivery so far down);
  // stamps on the steady clock, a little before now.
  for (int i = 1; i < 5; ++i) {
    EXPECT_NEAR(api::seconds_between(got.frames[static_cast<std::size_t>(i)].t, got.frames[static_cast<std::size_t>(i) - 1].t), 0.033,
                0.01);
  }
  const double age = api::seconds_between(steady_now(), got.frames[4].t);
  EXPECT_GT(age, 0.0);
  EXPECT_LT(age, 2.0);
  EXPECT_EQ(got.imu[2].gyro_radps, Eigen::Vector3d(0.1, 0.2, 0.3));
  EXPECT_DOUBLE_EQ(got.wheels[3].left_rad, 1.5);
  EXPECT_DOUBLE_EQ(got.wheels[3].right_rad, -1.5);

  const HealthSnapshot h = src->health();
  EXPECT_EQ(h.streams[static_cast<std::size_t>(Stream::kColor)].accepted, 5u);
  EXPECT_EQ(h.streams[static_cast<std::size_t>(Stream::kImu)].accepted, 5u);
  EXPECT_TRUE(h.stopped().empty());
  EXPECT_LT(h.clock_offset_s, 0.0);  // steady clock minus Unix time
  src->stop();
  // Once the publisher is quiet for the timeout, every stream is reported stopped.
  EXPECT_TRUE(eventually([&] { return src->health().stopped().size() == 5; }, 3000ms));
}

TEST_F(Ros2SourceTest, BadInputIsRejectedWithItsReasonNeverDelivered) {
  Collected got;
  Ros2SourceOptions so = source_options(2);
  so.depth_topic = "";  // color frames alone: each image is a frame or a counted rejection
  auto src = create_ros2_source(so, got.sink(), steady_now);
  ASSERT_EQ(src->start(), "");
  detail::SensorPublisher pub(publisher_options(2));
  ASSERT_TRUE(pub.wait_for_subscriber(5.0));
  std::this_thread::sleep_for(300ms);

  const api::CameraIntrinsics k = small_camera();
  std::int64_t t = unix_now_ns();
  const auto next = [&t] { return t += 10'000'000; };
  const api::Image color = solid(8, 6, api::PixelFormat::kRgb8, 1);
  const auto image_msg = [&](const api::Image& im, const char* enc, std::int64_t stamp, dds::ImageMsg& m) {
    detail::fill_image(im, enc, im.data->data(), im.data->size(), stamp, "cam", m);
  };
  dds::ImageMsg m;
  image_msg(color, "rgb8", next(), m);
  ASSERT_TRUE(pub.write_color(m));  // before any CameraInfo: no_camera_info
  std::vector<double> d;
  dds::CameraInfoMsg info;
  detail::fill_camera_info(k, next(), "cam", d, info);
  info.k[0] = 0.0;  // fx = 0: unusable
  ASSERT_TRUE(pub.write_camera_info(info));
  ASSERT_TRUE(eventually([&] {
    const auto h = src->health();
    return h.streams[0].by_reason[static_cast<std::size_t>(Reason::kNoCameraInfo)] == 1 &&
           h.streams[2].by_reason[static_cast<std::size_t>(Reason::kBadCameraInfo)] == 1;
  }));
  detail::fill_camera_info(k, next(), "cam", d, info);
  ASSERT_TRUE(pub.write_camera_info(info));
  ASSERT_TRUE(eventually([&] { return src->health().streams[2].accepted == 1; }));

  image_msg(color, "yuv422", next(), m);  // wrong encoding
  ASSERT_TRUE(pub.write_color(m));
  image_msg(solid(8, 6, api::PixelFormat::kDepthU16, 1), "16UC1", next(), m);  // depth on the color topic
  ASSERT_TRUE(pub.write_color(m));
  const api::Image big = solid(10, 6, api::PixelFormat::kRgb8, 1);  // not CameraInfo's size
  image_msg(big, "rgb8", next(), m);
  ASSERT_TRUE(pub.write_color(m));
  image_msg(color, "rgb8", next(), m);
  m.data._length = 20;  // data shorter than step * height
  ASSERT_TRUE(pub.write_color(m));
  image_msg(color, "rgb8", t + 5'000'000'000LL, m);  // 5 s in the future
  ASSERT_TRUE(pub.write_color(m));
  image_msg(color, "rgb8", t - 5'000'000'000LL, m);  // 5 s in the past: older than the stream's last
  ASSERT_TRUE(pub.write_color(m));
  image_msg(color, "rgb8", next(), m);  // a good one
  ASSERT_TRUE(pub.write_color(m));
  image_msg(color, "rgb8", t - 1'000'000, m);  // older than the good one: out of order
  ASSERT_TRUE(pub.write_color(m));

  dds::ImuMsg imu;
  detail::fill_imu(api::ImuSample{}, t - 5'000'000'000LL, "imu", imu);  // the IMU's first: 5 s late
  ASSERT_TRUE(pub.write_imu(imu));
  detail::fill_imu(api::ImuSample{}, next(), "imu", imu);
  imu.angular_velocity.x = std::nan("");
  ASSERT_TRUE(pub.write_imu(imu));
  detail::fill_imu(api::ImuSample{}, next(), "imu", imu);
  imu.linear_acceleration_covariance[0] = -1.0;  // not provided
  ASSERT_TRUE(pub.write_imu(imu));

  dds::JointStateMsg js;
  std::memset(&js, 0, sizeof js);
  js.header.stamp = dds::to_ros_time(next());
  js.header.frame_id = const_cast<char*>("");
  char* names[1] = {const_cast<char*>("left_wheel_joint")};
  double pos[1] = {1.0};
  js.name = {1, 1, names, false};
  js.position = {1, 1, pos, false};
  ASSERT_TRUE(pub.write_joint_state(js));  // the right wheel is missing

  ASSERT_TRUE(eventually([&] {
    const auto h = src->health();
    return h.streams[0].received == 9 && h.streams[3].received == 3 && h.streams[4].received == 1;
  }));
  const HealthSnapshot h = src->health();
  const auto& c = h.streams[static_cast<std::size_t>(Stream::kColor)];
  const auto n = [&c](Reason r) { return c.by_reason[static_cast<std::size_t>(r)]; };
  EXPECT_EQ(n(Reason::kNoCameraInfo), 1u);
  EXPECT_EQ(n(Reason::kEncoding), 2u);
  EXPECT_EQ(n(Reason::kSize), 2u);
  EXPECT_EQ(n(Reason::kStampFuture), 1u);
  EXPECT_EQ(n(Reason::kOutOfOrder), 2u);
  EXPECT_EQ(c.accepted, 1u);
  EXPECT_EQ(h.streams[3].by_reason[static_cast<std::size_t>(Reason::kStampStale)], 1u);
  EXPECT_EQ(h.streams[3].by_reason[static_cast<std::size_t>(Reason::kNonFinite)], 2u);
  EXPECT_EQ(h.streams[4].by_reason[static_cast<std::size_t>(Reason::kMissingJoint)], 1u);
  std::lock_guard l(got.m);
  EXPECT_EQ(got.frames.size(), 1u);
  EXPECT_TRUE(got.imu.empty());
  EXPECT_TRUE(got.wheels.empty());
}

// Images that never reach robotd (replaced in the reader's history, lost on the way, skipped by
// the driver) are counted from the gaps in the stamps: here the publisher skips them.
TEST_F(Ros2SourceTest, ImagesMissingFromTheStampSequenceAreCountedDropped) {
  Collected got;
  auto src = create_ros2_source(source_options(6), got.sink(), steady_now);
  ASSERT_EQ(src->start(), "");
  detail::SensorPublisher pub(publisher_options(6));
  ASSERT_TRUE(pub.wait_for_subscriber(5.0));
  std::this_thread::sleep_for(300ms);
  api::ImageFrame f;
  f.color = solid(8, 6, api::PixelFormat::kBgr8, 1);
  f.depth = solid(8, 6, api::PixelFormat::kDepthU16, 1);
  const std::int64_t t0 = unix_now_ns();
  int published = 0;
  for (int i = 0; i < 40; ++i) {
    if (i == 15 || i == 25 || i == 26) continue;  // the driver's (or the network's) losses
    ASSERT_TRUE(pub.publish_frame(f, small_camera(), t0 + i * 33'333'333LL));
    ++published;
  }
  ASSERT_TRUE(eventually([&] { return got.n_frames() == static_cast<std::size_t>(published); }));
  const HealthSnapshot h = src->health();
  for (Stream s : {Stream::kColor, Stream::kDepth}) {
    const StreamSnapshot& x = h.streams[static_cast<std::size_t>(s)];
    EXPECT_EQ(x.by_reason[static_cast<std::size_t>(Reason::kMissing)], 3u) << to_string(s);
    EXPECT_EQ(x.accepted, static_cast<std::uint64_t>(published));
  }
  const std::string m = metrics_text(h, "ros2");
  EXPECT_NE(m.find(R"(robotd_source_dropped_total{source="ros2",stream="color",reason="missing"} 3)"), std::string::npos) << m;
}

TEST_F(Ros2SourceTest, AFloodIsTakenOrCountedNeverACrash) {
  Collected got;
  Ros2SourceOptions so = source_options(3);
  so.reliable = false;  // best effort: what a flood over a real network meets
  auto src = create_ros2_source(so, got.sink(), steady_now);
  ASSERT_EQ(src->start(), "");
  detail::SensorPublisherOptions po = publisher_options(3);
  po.reliable = false;
  detail::SensorPublisher pub(po);
  ASSERT_TRUE(pub.wait_for_subscriber(5.0));
  std::this_thread::sleep_for(300ms);
  const std::int64_t t0 = unix_now_ns();
  api::ImageFrame f;
  f.color = solid(8, 6, api::PixelFormat::kBgr8, 1);
  f.depth = solid(8, 6, api::PixelFormat::kDepthU16, 1);
  for (int i = 0; i < 5000; ++i) {
    pub.publish_imu(api::ImuSample{}, t0 + i * 1000);  // 1 MHz of IMU
    if (i % 10 == 0) pub.publish_frame(f, small_camera(), t0 + i * 1000);
  }
  std::this_thread::sleep_for(500ms);
  const HealthSnapshot h = src->health();
  const auto& imu = h.streams[static_cast<std::size_t>(Stream::kImu)];
  EXPECT_GT(imu.received, 0u);
  EXPECT_EQ(imu.accepted, imu.received);  // every one taken is valid and in order
  std::lock_guard l(got.m);
  EXPECT_EQ(got.imu.size(), imu.accepted);
  for (std::size_t i = 1; i < got.frames.size(); ++i) EXPECT_GT(got.frames[i].t, got.frames[i - 1].t);
}

}  // namespace
}  // namespace server::live
