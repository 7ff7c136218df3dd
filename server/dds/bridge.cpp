#include "server/dds/bridge.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <sstream>
#include <thread>

#include "server/dds/detail/types.hpp"

namespace server::dds {

using detail::Topic;

struct Bridge::Impl {
  BridgeOptions options;
  StateBus& bus;
  CommandArbiter& arbiter;
  GoalSink goal_sink;
  std::int64_t unix_offset_ns = 0;  // unix time = bus time + offset

  detail::Participant participant;
  std::array<detail::Entity, 6> topics;
  detail::Entity pose_writer, odom_writer, slip_writer, state_writer;
  detail::Entity cmd_vel_reader, goal_reader;

  mutable std::mutex mutex;  // counters, token bucket
  BridgeCounters counters;
  double tokens = 0.0;
  std::chrono::steady_clock::time_point last_refill;

  std::atomic<bool> stop{false};
  std::thread thread;
  StateBus::Subscription subscription;

  static constexpr std::size_t kMaxQueuedStates = 64;  // ~2 s at 30 Hz
  std::mutex queue_mutex;  // the fields below
  std::condition_variable queue_cv;
  std::deque<Versioned<api::RobotState>> queue;
  std::uint64_t queued_version = 0;
  std::uint64_t slip_seen = 0;
  bool slip_pending = false;
  bool bus_closed = false;
  std::uint64_t start_version = 0;  // the bus's state version when the bridge started
  detail::StateStrings strings;  // the publisher thread's

  Impl(BridgeOptions o, StateBus& b, CommandArbiter& a, GoalSink g)
      : options(std::move(o)), bus(b), arbiter(a), goal_sink(std::move(g)) {}

  std::int64_t unix_ns(api::Time bus_time) const { return bus_time.ns() + unix_offset_ns; }

  void count(std::uint64_t BridgeCounters::*field, std::uint64_t n = 1) {
    std::lock_guard lock(mutex);
    counters.*field += n;
  }

  dds_entity_t topic(Topic t) {
    auto& e = topics[static_cast<std::size_t>(t)];
    if (!e) {
      const std::string name = ros_topic_name(options.robot_name, detail::topic_info(t).leaf);
      const dds_entity_t tp =
          dds_create_topic(participant.participant.get(), detail::topic_info(t).descriptor, name.c_str(), nullptr, nullptr);
      if (tp < 0) throw DdsError("cannot create DDS topic " + name + ": " + detail::retcode_text(tp));
      e = detail::Entity(tp);
    }
    return e.get();
  }

  detail::Entity make_writer(Topic t) {
    const detail::Qos q = detail::endpoint_qos(t);
    const dds_entity_t w = dds_create_writer(participant.participant.get(), topic(t), q.get(), nullptr);
    if (w < 0)
      throw DdsError(std::string("cannot create the DDS writer for ") + detail::topic_info(t).leaf + ": " +
                     detail::retcode_text(w));
    return detail::Entity(w);
  }

  detail::Entity make_reader(Topic t, void (*on_data)(dds_entity_t, void*)) {
    const detail::Qos q = detail::endpoint_qos(t);
    dds_listener_t* l = dds_create_listener(this);
    dds_lset_data_available(l, on_data);
    const dds_entity_t r = dds_create_reader(participant.participant.get(), topic(t), q.get(), l);
    dds_delete_listener(l);  // the reader keeps a copy
    if (r < 0)
      throw DdsError(std::string("cannot create the DDS reader for ") + detail::topic_info(t).leaf + ": " +
                     detail::retcode_text(r));
    return detail::Entity(r);
  }

  void write(const detail::Entity& writer, const void* sample, std::uint64_t BridgeCounters::*published) {
    const dds_return_t rc = dds_write(writer.get(), sample);
    count(rc < 0 ? &BridgeCounters::write_errors : published);
  }

  // ---- subscriptions (Cyclone's listener threads) ----
  bool take_token() {
    std::lock_guard lock(mutex);
    const auto now = std::chrono::steady_clock::now();
    const double dt = std::chrono::duration<double>(now - last_refill).count();
    last_refill = now;
    tokens = std::min(options.cmd_vel_burst, tokens + dt * options.cmd_vel_max_rate_hz);
    if (tokens < 1.0) {
      ++counters.cmd_vel_rejected_rate;
      return false;
    }
    tokens -= 1.0;
    return true;
  }

  void on_cmd_vel(const detail::TwistMsg& t) {
    count(&BridgeCounters::cmd_vel_received);
    switch (detail::check_cmd_vel(t)) {
      case detail::CmdVelCheck::kNonFinite:
        count(&BridgeCounters::cmd_vel_rejected_non_finite);
        // The arbiter drops it too and counts it in rejected_non_finite, as for every interface.
        arbiter.teleop(api::TeleopCommand{std::nan(""), std::nan("")});
        return;
      case detail::CmdVelCheck::kOutOfRange: count(&BridgeCounters::cmd_vel_rejected_out_of_range); return;
      case detail::CmdVelCheck::kOk: break;
    }
    if (!take_token()) return;
    count(&BridgeCounters::cmd_vel_accepted);
    arbiter.teleop(api::TeleopCommand{t.linear.x, t.angular.z});  // clamps to the drive limits, deadman, e-stop: as REST
  }

  void on_goal_pose(const detail::PoseStampedMsg& m) {
    count(&BridgeCounters::goal_pose_received);
    api::GoalRequest g;
    std::string why;
    switch (detail::check_goal_pose(m, options.map_frame, g, why)) {
      case detail::GoalCheck::kWrongFrame: count(&BridgeCounters::goal_pose_rejected_frame); return;
      case detail::GoalCheck::kInvalid: count(&BridgeCounters::goal_pose_rejected_invalid); return;
      case detail::GoalCheck::kOk: break;
    }
    const std::string refused = goal_sink ? goal_sink(g) : std::string("no goal handler");
    count(refused.empty() ? &BridgeCounters::goal_pose_accepted : &BridgeCounters::goal_pose_rejected_by_sink);
  }

  static void cmd_vel_available(dds_entity_t reader, void* arg) {
    auto* self = static_cast<Impl*>(arg);
    detail::take_all<detail::TwistMsg>(reader, [self](const detail::TwistMsg& m) { self->on_cmd_vel(m); });
  }
  static void goal_available(dds_entity_t reader, void* arg) {
    auto* self = static_cast<Impl*>(arg);
    detail::take_all<detail::PoseStampedMsg>(reader, [self](const detail::PoseStampedMsg& m) { self->on_goal_pose(m); });
  }

  // ---- publications (the bridge's thread) ----
  void publish_state(const Versioned<api::RobotState>& st) {
    const std::int64_t t = unix_ns(st.value.stamp);
    detail::PoseStampedMsg pose;
    detail::fill_pose(st.value, t, strings, pose);
    write(pose_writer, &pose, &BridgeCounters::pose_published);
    detail::OdometryMsg odom;
    detail::fill_odom(st.value, t, strings, odom);
    write(odom_writer, &odom, &BridgeCounters::odom_published);
    detail::RobotStateMsg state;
    detail::fill_state(st.value, st.version, t, strings, state);
    write(state_writer, &state, &BridgeCounters::state_published);
  }

  // Called by the StateBus after every change, on the writer's thread: queues each new state (so
  // a publisher thread that was not scheduled in time still publishes every version) and flags new
  // slip points. Short: one copy of the state, no DDS call.
  void on_bus_change(const BusVersions& v) {
    std::unique_lock lock(queue_mutex);
    if (v.state != queued_version) {
      lock.unlock();
      Versioned<api::RobotState> st = bus.state();
      lock.lock();
      if (st.version > queued_version) {
        queued_version = st.version;
        queue.push_back(std::move(st));
        if (queue.size() > kMaxQueuedStates) {
          queue.pop_front();  // the publisher is > 2 s behind: drop the oldest, counted as skipped
        }
      }
    }
    if (v.slip != slip_seen) {
      slip_seen = v.slip;
      slip_pending = true;
    }
    if (v.closed) bus_closed = true;
    queue_cv.notify_one();
  }

  void run() {
    // The version before the first one this bridge must publish (the bus's current one at start).
    std::uint64_t state_version = start_version > 0 ? start_version - 1 : 0;
    std::uint64_t slip_seq = bus.versions().slip;  // new slip points only
    for (;;) {
      std::deque<Versioned<api::RobotState>> states;
      bool slip = false;
      {
        std::unique_lock lock(queue_mutex);
        queue_cv.wait_for(lock, std::chrono::milliseconds(100),
                          [this] { return stop.load() || bus_closed || !queue.empty() || slip_pending; });
        if (stop.load() || (bus_closed && queue.empty())) return;
        states.swap(queue);
        slip = slip_pending;
        slip_pending = false;
      }
      for (const auto& st : states) {
        if (st.version > state_version + 1)
          count(&BridgeCounters::state_versions_skipped, st.version - state_version - 1);
        state_version = st.version;
        publish_state(st);
      }
      while (slip) {
        const SeriesSlice<api::SlipPoint> slice = bus.slip_since(slip_seq, 256);
        for (const api::SlipPoint& p : slice.points) {
          detail::SlipStatusMsg m;
          detail::fill_slip(p, unix_ns(p.t), strings, m);
          write(slip_writer, &m, &BridgeCounters::slip_published);
        }
        slip_seq = slice.points.empty() ? slice.last_seq : slice.points.back().seq;
        slip = slice.more;
      }
    }
  }
};

Bridge::Bridge(BridgeOptions options, StateBus& bus, CommandArbiter& arbiter, GoalSink goal_sink)
    : impl_(std::make_unique<Impl>(std::move(options), bus, arbiter, std::move(goal_sink))) {
  Impl& m = *impl_;
  validate_robot_name(m.options.robot_name);
  if (!(m.options.cmd_vel_max_rate_hz > 0.0) || !(m.options.cmd_vel_burst >= 1.0))
    throw std::invalid_argument("BridgeOptions: cmd_vel_max_rate_hz must be > 0 and cmd_vel_burst >= 1");
  if (!m.options.clock) {
    m.options.clock = [] {
      return api::Time::from_ns(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                    std::chrono::steady_clock::now().time_since_epoch())
                                    .count());
    };
  }
  const std::int64_t unix_now = std::chrono::duration_cast<std::chrono::nanoseconds>(
                                    std::chrono::system_clock::now().time_since_epoch())
                                    .count();
  m.unix_offset_ns = unix_now - m.options.clock().ns();
  m.strings.map_frame = m.options.map_frame;
  m.strings.base_frame = m.options.base_frame;
  m.strings.name = m.options.robot_name;
  m.tokens = m.options.cmd_vel_burst;
  m.last_refill = std::chrono::steady_clock::now();

  m.participant = detail::create_participant(m.options.domain_id, m.options.cyclone_config);
  m.pose_writer = m.make_writer(Topic::kPose);
  m.odom_writer = m.make_writer(Topic::kOdom);
  m.slip_writer = m.make_writer(Topic::kSlip);
  m.state_writer = m.make_writer(Topic::kState);
  m.cmd_vel_reader = m.make_reader(Topic::kCmdVel, &Impl::cmd_vel_available);
  m.goal_reader = m.make_reader(Topic::kGoalPose, &Impl::goal_available);
  m.slip_seen = bus.versions().slip;
  m.start_version = bus.versions().state;
  m.thread = std::thread([&m] { m.run(); });
  m.subscription = bus.subscribe([&m](const BusVersions& v) { m.on_bus_change(v); });
  m.on_bus_change(bus.versions());  // the state already on the bus, if any
}

Bridge::~Bridge() {
  Impl& m = *impl_;
  m.subscription.reset();  // once it returns, the listener is not running and never runs again
  m.stop = true;
  m.queue_cv.notify_one();
  if (m.thread.joinable()) m.thread.join();
  // Readers first: dds_delete returns once their listeners are done, so nothing calls into the
  // arbiter or the goal sink afterwards.
  m.goal_reader.reset();
  m.cmd_vel_reader.reset();
}

BridgeCounters Bridge::counters() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->counters;
}

const BridgeOptions& Bridge::options() const { return impl_->options; }

std::string Bridge::metrics_text() const {
  const BridgeCounters c = counters();
  std::ostringstream o;
  o << "# HELP robotd_dds_cmd_vel_total cmd_vel samples by outcome.\n# TYPE robotd_dds_cmd_vel_total counter\n";
  auto line = [&o](const char* family, const char* label, const char* value, std::uint64_t n) {
    o << family << "{" << label << "=\"" << value << "\"} " << n << "\n";
  };
  line("robotd_dds_cmd_vel_total", "result", "accepted", c.cmd_vel_accepted);
  line("robotd_dds_cmd_vel_total", "result", "rejected_non_finite", c.cmd_vel_rejected_non_finite);
  line("robotd_dds_cmd_vel_total", "result", "rejected_out_of_range", c.cmd_vel_rejected_out_of_range);
  line("robotd_dds_cmd_vel_total", "result", "rejected_rate", c.cmd_vel_rejected_rate);
  o << "# HELP robotd_dds_goal_pose_total goal_pose samples by outcome.\n# TYPE robotd_dds_goal_pose_total counter\n";
  line("robotd_dds_goal_pose_total", "result", "accepted", c.goal_pose_accepted);
  line("robotd_dds_goal_pose_total", "result", "rejected_frame", c.goal_pose_rejected_frame);
  line("robotd_dds_goal_pose_total", "result", "rejected_invalid", c.goal_pose_rejected_invalid);
  line("robotd_dds_goal_pose_total", "result", "rejected_by_sink", c.goal_pose_rejected_by_sink);
  o << "# HELP robotd_dds_published_total Samples written by topic.\n# TYPE robotd_dds_published_total counter\n";
  line("robotd_dds_published_total", "topic", "pose", c.pose_published);
  line("robotd_dds_published_total", "topic", "odom", c.odom_published);
  line("robotd_dds_published_total", "topic", "state", c.state_published);
  line("robotd_dds_published_total", "topic", "slip", c.slip_published);
  o << "# TYPE robotd_dds_state_versions_skipped_total counter\nrobotd_dds_state_versions_skipped_total "
    << c.state_versions_skipped << "\n# TYPE robotd_dds_write_errors_total counter\nrobotd_dds_write_errors_total "
    << c.write_errors << "\n";
  return o.str();
}

std::string BridgeSlot::start(BridgeOptions options, StateBus& bus, CommandArbiter& arbiter, GoalSink goal_sink) {
  reset();
  try {
    auto b = std::make_unique<Bridge>(std::move(options), bus, arbiter, std::move(goal_sink));
    std::lock_guard lock(mutex_);
    bridge_ = std::move(b);
    return "";
  } catch (const std::exception& e) {  // DdsError, std::invalid_argument
    return e.what();
  }
}

void BridgeSlot::reset() {
  std::lock_guard lock(mutex_);
  bridge_.reset();
}

bool BridgeSlot::running() const {
  std::lock_guard lock(mutex_);
  return static_cast<bool>(bridge_);
}

std::string BridgeSlot::metrics_text() const {
  std::lock_guard lock(mutex_);
  return bridge_ ? bridge_->metrics_text() : std::string();
}

}  // namespace server::dds
