// The ros2 source: sensor_msgs topics over Cyclone DDS (ROS 2 wire layout, api/dds/sensor_msgs.idl)
// into api::ImageFrame / ImuSample / WheelSample on robotd's clock. Samples are taken in
// Cyclone's listener threads (one per reader callback), converted with one copy per image and
// handed to the sink there; the pairing, the stamp checks and the intrinsics share one mutex.

#include <array>
#include <cmath>
#include <cstring>
#include <mutex>
#include <stdexcept>

#include "server/dds/names.hpp"
#include "server/dds/detail/types.hpp"
#include "input_core.hpp"
#include "server/live/image_encoding.hpp"
#include "server/live/source.hpp"

namespace server::live {

namespace detail = server::dds::detail;

std::string dds_topic_name(const std::string& ros_topic, const std::string& ros_namespace) {
  auto bad = [&](const std::string& why) {
    throw std::invalid_argument("topic \"" + ros_topic + "\" " + why +
                                " (ROS 2 names: tokens of letters, digits and '_', not starting with a digit, "
                                "separated by '/')");
  };
  if (ros_topic.empty()) bad("is empty");
  std::string full = ros_topic.front() == '/' ? ros_topic.substr(1) : ros_namespace + "/" + ros_topic;
  std::size_t start = 0;
  while (true) {
    const std::size_t slash = full.find('/', start);
    const std::string token = full.substr(start, slash == std::string::npos ? std::string::npos : slash - start);
    if (token.empty()) bad("has an empty token");
    if (token.front() >= '0' && token.front() <= '9') bad("has a token starting with a digit");
    for (char c : token)
      if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_'))
        bad(std::string("contains '") + c + "'");
    if (slash == std::string::npos) break;
    start = slash + 1;
  }
  return "rt/" + full;
}

namespace {

api::Time stamp_of(const detail::TimeMsg& t) { return api::Time::from_ns(detail::from_ros_time(t)); }

// CameraInfo -> intrinsics; nullopt when unusable (kBadCameraInfo).
std::optional<api::CameraIntrinsics> intrinsics_of(const detail::CameraInfoMsg& m) {
  api::CameraIntrinsics k;
  k.width = static_cast<int>(m.width);
  k.height = static_cast<int>(m.height);
  k.fx = m.k[0];
  k.fy = m.k[4];
  k.cx = m.k[2];
  k.cy = m.k[5];
  if (m.width == 0 || m.height == 0 || m.width > 8192 || m.height > 8192) return std::nullopt;
  for (double v : {k.fx, k.fy, k.cx, k.cy})
    if (!std::isfinite(v)) return std::nullopt;
  if (!(k.fx > 0.0) || !(k.fy > 0.0)) return std::nullopt;
  if (m.binning_x > 1 || m.binning_y > 1 || m.roi.width != 0 || m.roi.height != 0) return std::nullopt;  // not supported
  const std::string model = m.distortion_model ? m.distortion_model : "";
  const std::uint32_t n = m.d._length;
  if (model == "plumb_bob" || model.empty()) {
    if (n != 0 && n != 4 && n != 5) return std::nullopt;
  } else if (model == "rational_polynomial") {
    // k1 k2 p1 p2 k3 k4 k5 k6: usable as plumb bob only when k4..k6 are zero.
    for (std::uint32_t i = 5; i < n; ++i)
      if (m.d._buffer[i] != 0.0) return std::nullopt;
  } else {
    return std::nullopt;  // equidistant etc.: the engine's camera model is plumb bob
  }
  bool all_zero = true;
  for (std::uint32_t i = 0; i < std::min<std::uint32_t>(n, 5); ++i) {
    if (!std::isfinite(m.d._buffer[i])) return std::nullopt;
    all_zero = all_zero && m.d._buffer[i] == 0.0;
  }
  if (!all_zero) k.distortion.assign(m.d._buffer, m.d._buffer + std::min<std::uint32_t>(n, 5));
  return k;
}

bool same(const api::CameraIntrinsics& a, const api::CameraIntrinsics& b) {
  return a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy && a.cx == b.cx &&
         a.cy == b.cy && a.distortion == b.distortion;
}

class Ros2Source final : public Source {
 public:
  Ros2Source(Ros2SourceOptions o, SampleSink sink, Clock clock)
      : o_(std::move(o)),
        sink_(std::move(sink)),
        core_(o_.stream_timeout_s, ClockMapperOptions{o_.max_stamp_age_s, o_.max_stamp_lead_s, 1000, 10},
              FramePairerOptions{o_.pair_tolerance_s, 4, !o_.depth_topic.empty()}, sink_, std::move(clock)) {
    if (o_.color_topic.empty()) throw std::invalid_argument("ros2 source: the color topic cannot be empty");
    if (!(o_.stream_timeout_s > 0.0) || !(o_.max_stamp_age_s > 0.0) || !(o_.max_stamp_lead_s > 0.0))
      throw std::invalid_argument("ros2 source: timeouts must be > 0");
    const std::array<const std::string*, kStreamCount> topics = {&o_.color_topic, &o_.depth_topic,
                                                                  &o_.camera_info_topic, &o_.imu_topic,
                                                                  &o_.wheels_topic};
    for (std::size_t i = 0; i < kStreamCount; ++i) {
      if (topics[i]->empty()) continue;
      dds_names_[i] = dds_topic_name(*topics[i], o_.ros_namespace);  // throws on a bad name
      core_.health().expect(static_cast<Stream>(i));
    }
    if (o_.camera_info_topic.empty()) intrinsics_ = o_.intrinsics;
  }
  ~Ros2Source() override { stop(); }

  std::string start() override {
    if (participant_.participant) return "";
    try {
      participant_ = detail::create_participant(o_.domain_id, o_.cyclone_config);
      static const dds_topic_descriptor_t* descriptors[kStreamCount] = {
          &sensor_msgs_msg_dds__Image__desc, &sensor_msgs_msg_dds__Image__desc, &sensor_msgs_msg_dds__CameraInfo__desc,
          &sensor_msgs_msg_dds__Imu__desc, &sensor_msgs_msg_dds__JointState__desc};
      static void (*callbacks[kStreamCount])(dds_entity_t, void*) = {&color_available, &depth_available,
                                                                     &info_available, &imu_available,
                                                                     &wheels_available};
      for (std::size_t i = 0; i < kStreamCount; ++i) {
        if (dds_names_[i].empty()) continue;
        // One topic entity per name: color and depth share a type, CameraInfo has its own.
        const dds_entity_t tp = dds_create_topic(participant_.participant.get(), descriptors[i],
                                                 dds_names_[i].c_str(), nullptr, nullptr);
        if (tp < 0) throw dds::DdsError("cannot create DDS topic " + dds_names_[i] + ": " + detail::retcode_text(tp));
        topics_[i] = detail::Entity(tp);
        const bool image = i <= 1;
        const detail::Qos q = detail::sensor_qos(o_.reliable, image ? 4 : 50);
        dds_listener_t* l = dds_create_listener(this);
        dds_lset_data_available(l, callbacks[i]);
        const dds_entity_t r = dds_create_reader(participant_.participant.get(), tp, q.get(), l);
        dds_delete_listener(l);
        if (r < 0) throw dds::DdsError("cannot create the DDS reader on " + dds_names_[i] + ": " + detail::retcode_text(r));
        readers_[i] = detail::Entity(r);
      }
    } catch (const std::exception& e) {
      stop();
      return std::string("ros2 source: ") + e.what();
    }
    return "";
  }

  void stop() override {
    for (auto& r : readers_) r.reset();  // returns once the reader's listener is done
    for (auto& t : topics_) t.reset();
    participant_ = {};
  }

  HealthSnapshot health() const override {
    HealthSnapshot h = core_.snapshot();
    // What DDS itself lost or refused before a listener saw it (best-effort gaps, full reader
    // caches), counted as overflow drops.
    for (std::size_t i = 0; i < kStreamCount; ++i) {
      if (!readers_[i]) continue;
      dds_sample_lost_status_t lost{};
      dds_sample_rejected_status_t rejected{};
      dds_get_sample_lost_status(readers_[i].get(), &lost);
      dds_get_sample_rejected_status(readers_[i].get(), &rejected);
      h.streams[i].by_reason[static_cast<std::size_t>(Reason::kOverflow)] += lost.total_count + rejected.total_count;
    }
    return h;
  }
  const char* type() const override { return "ros2"; }

 private:
  static void color_available(dds_entity_t r, void* self) {
    detail::take_all<detail::ImageMsg>(r, [self](const detail::ImageMsg& m) { static_cast<Ros2Source*>(self)->on_image(m, true); });
  }
  static void depth_available(dds_entity_t r, void* self) {
    detail::take_all<detail::ImageMsg>(r, [self](const detail::ImageMsg& m) { static_cast<Ros2Source*>(self)->on_image(m, false); });
  }
  static void info_available(dds_entity_t r, void* self) {
    detail::take_all<detail::CameraInfoMsg>(r, [self](const detail::CameraInfoMsg& m) { static_cast<Ros2Source*>(self)->on_info(m); });
  }
  static void imu_available(dds_entity_t r, void* self) {
    detail::take_all<detail::ImuMsg>(r, [self](const detail::ImuMsg& m) { static_cast<Ros2Source*>(self)->on_imu(m); });
  }
  static void wheels_available(dds_entity_t r, void* self) {
    detail::take_all<detail::JointStateMsg>(r, [self](const detail::JointStateMsg& m) { static_cast<Ros2Source*>(self)->on_wheels(m); });
  }

  std::optional<ClockMapper::Result> admit(Stream s, const detail::TimeMsg& stamp, api::Time arrival) {
    return core_.admit(s, stamp_of(stamp), arrival);
  }

  void on_image(const detail::ImageMsg& m, bool color) {
    const Stream s = color ? Stream::kColor : Stream::kDepth;
    const api::Time arrival = core_.now();
    core_.health().received(s, arrival);
    std::lock_guard lock(mutex_);  // the intrinsics: announced before the frame that uses them
    const auto admitted = admit(s, m.header.stamp, arrival);
    if (!admitted) return;
    if (!intrinsics_) {
      core_.health().count(s, Reason::kNoCameraInfo);
      return;
    }
    if (static_cast<int>(m.width) != intrinsics_->width || static_cast<int>(m.height) != intrinsics_->height) {
      core_.health().count(s, Reason::kSize);
      return;
    }
    RawImage raw;
    raw.width = m.width;
    raw.height = m.height;
    raw.encoding = m.encoding ? m.encoding : "";
    raw.big_endian = m.is_bigendian != 0;
    raw.step = m.step;
    raw.data = m.data._buffer;
    raw.size = m.data._length;
    ConvertedImage c = convert_image(raw, color ? ImageRole::kColor : ImageRole::kDepth);
    if (!c.image) {
      core_.health().count(s, c.reason);
      return;
    }
    core_.image(color, *admitted, std::move(*c.image));
  }

  void on_info(const detail::CameraInfoMsg& m) {
    const api::Time arrival = core_.now();
    core_.health().received(Stream::kCameraInfo, arrival);
    std::optional<api::CameraIntrinsics> k = intrinsics_of(m);
    std::lock_guard lock(mutex_);
    if (!k) {
      core_.health().count(Stream::kCameraInfo, Reason::kBadCameraInfo);
      return;
    }
    core_.health().accepted(Stream::kCameraInfo, 0.0);  // not stamped against anything: latency not tracked
    if (intrinsics_ && same(*intrinsics_, *k)) return;
    intrinsics_ = *k;
    if (sink_.intrinsics) sink_.intrinsics(*k);
  }

  void on_imu(const detail::ImuMsg& m) {
    const api::Time arrival = core_.now();
    core_.health().received(Stream::kImu, arrival);
    api::ImuSample s;
    s.gyro_radps = {m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z};
    s.accel_mps2 = {m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z};
    const bool provided = m.angular_velocity_covariance[0] != -1.0 && m.linear_acceleration_covariance[0] != -1.0;
    if (!provided || !s.gyro_radps.allFinite() || !s.accel_mps2.allFinite()) {
      core_.health().count(Stream::kImu, Reason::kNonFinite);
      return;
    }
    const auto admitted = admit(Stream::kImu, m.header.stamp, arrival);
    if (!admitted) return;
    s.t = *admitted->t;
    core_.health().accepted(Stream::kImu, admitted->latency_s);
    if (sink_.imu) sink_.imu(s);
  }

  void on_wheels(const detail::JointStateMsg& m) {
    const api::Time arrival = core_.now();
    core_.health().received(Stream::kWheels, arrival);
    std::optional<double> left, right;
    for (std::uint32_t i = 0; i < m.name._length && i < m.position._length; ++i) {
      const char* n = m.name._buffer[i];
      if (!n) continue;
      if (o_.left_wheel_joint == n) left = m.position._buffer[i];
      if (o_.right_wheel_joint == n) right = m.position._buffer[i];
    }
    if (!left || !right) {
      core_.health().count(Stream::kWheels, Reason::kMissingJoint);
      return;
    }
    if (!std::isfinite(*left) || !std::isfinite(*right)) {
      core_.health().count(Stream::kWheels, Reason::kNonFinite);
      return;
    }
    const auto admitted = admit(Stream::kWheels, m.header.stamp, arrival);
    if (!admitted) return;
    core_.health().accepted(Stream::kWheels, admitted->latency_s);
    if (sink_.wheels) sink_.wheels(api::WheelSample{*admitted->t, *left, *right});
  }

  const Ros2SourceOptions o_;
  const SampleSink sink_;
  InputCore core_;
  std::array<std::string, kStreamCount> dds_names_;
  std::mutex mutex_;  // the intrinsics
  std::optional<api::CameraIntrinsics> intrinsics_;

  detail::Participant participant_;
  std::array<detail::Entity, kStreamCount> topics_, readers_;
};

}  // namespace

std::unique_ptr<Source> create_ros2_source(Ros2SourceOptions options, SampleSink sink, Clock clock) {
  return std::make_unique<Ros2Source>(std::move(options), std::move(sink), std::move(clock));
}

}  // namespace server::live
