#pragma once
// Helpers of the DDS tests: the loopback-only Cyclone configuration, a domain id of the test's own
// (so parallel test runs and other sessions on this host do not see each other), and a subscriber /
// publisher on real Cyclone participants.

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "server/dds/bridge.hpp"
#include "server/dds/detail/types.hpp"

namespace dds_test {

namespace detail = server::dds::detail;
using nlohmann::json;
using namespace std::chrono_literals;

inline std::string loopback_uri() { return std::string("file://") + ROBOT_DDS_LOOPBACK_XML; }

/// CYCLONEDDS_URI -> the loopback configuration (before the first participant of the process).
inline void use_loopback() { ::setenv("CYCLONEDDS_URI", loopback_uri().c_str(), 1); }

/// A domain id for this test process: 20..219, offset by `k` for separate groups.
inline std::uint32_t test_domain(int k = 0) {
  return static_cast<std::uint32_t>(20 + (static_cast<int>(::getpid()) * 7 + k) % 200);
}

/// A robot name unique to this process.
inline std::string unique_name(const std::string& base) { return base + "_" + std::to_string(::getpid()); }

template <class Pred>
bool wait_until(Pred&& pred, std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(10ms);
  }
  return pred();
}

/// One reader on rt/<robot>/<leaf> with the subscriber QoS of docs/dds.md.
class Sub {
 public:
  /// keep_all: the reader never drops a sample its process has not taken yet (counting tests).
  Sub(std::uint32_t domain, const std::string& robot, detail::Topic topic, bool keep_all = false)
      : topic_(topic), p_(detail::create_participant(domain, "")) {
    name_ = server::dds::ros_topic_name(robot, detail::topic_info(topic).leaf);
    t_ = detail::Entity(dds_create_topic(p_.participant.get(), detail::topic_info(topic).descriptor, name_.c_str(),
                                         nullptr, nullptr));
    const detail::Qos q = detail::subscriber_qos(topic);
    if (keep_all) dds_qset_history(q.get(), DDS_HISTORY_KEEP_ALL, 0);
    r_ = detail::Entity(dds_create_reader(p_.participant.get(), t_.get(), q.get(), nullptr));
  }
  bool ok() const { return static_cast<bool>(r_); }
  dds_entity_t reader() const { return r_.get(); }

  bool wait_matched(std::chrono::milliseconds timeout = 5000ms) {
    return wait_until([this] {
      dds_subscription_matched_status_t st{};
      dds_get_subscription_matched_status(r_.get(), &st);
      return st.current_count > 0;
    }, timeout);
  }

  /// Takes everything available now, as JSON (sample_to_json), with "source_timestamp_ns".
  std::vector<json> take() {
    std::vector<json> out;
    for (;;) {
      void* samples[16] = {};
      dds_sample_info_t infos[16];
      const dds_return_t n = dds_take(r_.get(), samples, infos, 16, 16);
      if (n <= 0) break;
      for (dds_return_t i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        json j = detail::sample_to_json(topic_, samples[i]);
        j["source_timestamp_ns"] = infos[i].source_timestamp;
        out.push_back(std::move(j));
      }
      dds_return_loan(r_.get(), samples, n);
    }
    return out;
  }

  /// Takes until at least n samples arrived (or the timeout); returns all of them.
  std::vector<json> wait_for(std::size_t n, std::chrono::milliseconds timeout = 5000ms) {
    std::vector<json> all;
    wait_until([&] {
      for (auto& j : take()) all.push_back(std::move(j));
      return all.size() >= n;
    }, timeout);
    return all;
  }

  /// The first matched writer's endpoint data (topic name, type name, QoS); nullptr if none.
  std::unique_ptr<dds_builtintopic_endpoint_t, void (*)(dds_builtintopic_endpoint_t*)> matched_writer() {
    auto free_ep = [](dds_builtintopic_endpoint_t* e) {
      if (e) dds_builtintopic_free_endpoint(e);
    };
    dds_instance_handle_t h[4];
    const dds_return_t n = dds_get_matched_publications(r_.get(), h, 4);
    if (n <= 0) return {nullptr, free_ep};
    return {dds_get_matched_publication_data(r_.get(), h[0]), free_ep};
  }

 private:
  detail::Topic topic_;
  detail::Participant p_;
  std::string name_;
  detail::Entity t_, r_;
};

/// One writer on rt/<robot>/<leaf> (cmd_vel, goal_pose) with ROS 2's default profile.
class Pub {
 public:
  Pub(std::uint32_t domain, const std::string& robot, detail::Topic topic)
      : p_(detail::create_participant(domain, "")) {
    const std::string name = server::dds::ros_topic_name(robot, detail::topic_info(topic).leaf);
    t_ = detail::Entity(dds_create_topic(p_.participant.get(), detail::topic_info(topic).descriptor, name.c_str(),
                                         nullptr, nullptr));
    const detail::Qos q = detail::publisher_qos(topic);
    w_ = detail::Entity(dds_create_writer(p_.participant.get(), t_.get(), q.get(), nullptr));
  }
  bool ok() const { return static_cast<bool>(w_); }
  bool wait_matched(std::chrono::milliseconds timeout = 5000ms) {
    return wait_until([this] {
      dds_publication_matched_status_t st{};
      dds_get_publication_matched_status(w_.get(), &st);
      return st.current_count > 0;
    }, timeout);
  }
  bool write(const void* sample) { return dds_write(w_.get(), sample) == DDS_RETCODE_OK; }

  bool twist(double v, double w, double vy = 0.0) {
    detail::TwistMsg t{};
    t.linear.x = v;
    t.linear.y = vy;
    t.angular.z = w;
    return write(&t);
  }

  bool pose(const std::string& frame, double x, double y, double yaw, double qscale = 1.0) {
    detail::PoseStampedMsg m{};
    std::string f = frame;
    m.header.frame_id = f.data();
    m.pose.position.x = x;
    m.pose.position.y = y;
    m.pose.orientation.z = std::sin(yaw / 2.0) * qscale;
    m.pose.orientation.w = std::cos(yaw / 2.0) * qscale;
    return write(&m);
  }

 private:
  detail::Participant p_;
  detail::Entity t_, w_;
};

}  // namespace dds_test
