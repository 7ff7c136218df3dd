// dds_echo: prints the samples of one robotd DDS topic as JSON lines (docs/dds.md), for people and
// for tests. Each line: {"topic", "type", "source_timestamp_ns", "received_ns", "data": {...}} with
// the ROS message's fields in "data" (NaN -> null).
//
//   dds_echo --robot-name NAME --topic pose|odom|slip|state|cmd_vel|goal_pose
//            [--dds-domain N] [--config XML_OR_URI] [--count N] [--timeout SECONDS]
//
// Exit status: 0 when --count samples were printed (or, without --count, at --timeout or on
// SIGINT/SIGTERM); 1 when --timeout passed before --count samples; 2 on a bad command line;
// 3 when DDS cannot start.

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <chrono>
#include <stdexcept>
#include <string>

#include "server/dds/names.hpp"
#include "server/dds/detail/types.hpp"

namespace {

namespace detail = server::dds::detail;

volatile std::sig_atomic_t g_signal = 0;
extern "C" void on_signal(int s) { g_signal = s; }

const char* kUsage =
    "usage: dds_echo --robot-name NAME --topic pose|odom|slip|state|cmd_vel|goal_pose\n"
    "                [--dds-domain N] [--config XML_OR_URI] [--count N] [--timeout SECONDS]\n"
    "  prints each sample of rt/NAME/TOPIC as one JSON line on stdout\n"
    "  --robot-name  the robot's namespace (default: robot)\n"
    "  --dds-domain  DDS domain id 0..232 (default: 0)\n"
    "  --config      Cyclone DDS XML or file URI (default: CYCLONEDDS_URI / Cyclone's defaults)\n"
    "  --count       exit 0 after N samples\n"
    "  --timeout     stop after SECONDS; exit 1 if --count samples did not arrive by then\n";

struct Args {
  std::string robot_name = "robot";
  std::string topic;
  long domain = 0;
  std::string config;
  long count = -1;
  double timeout_s = -1.0;
};

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(f + " needs a value");
      return argv[++i];
    };
    auto integer = [&](long lo, long hi) {
      const std::string v = value();
      std::size_t used = 0;
      long x = 0;
      try {
        x = std::stol(v, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used == 0 || used != v.size() || x < lo || x > hi)
        throw std::invalid_argument(f + " must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
      return x;
    };
    if (f == "--robot-name") a.robot_name = value();
    else if (f == "--topic") a.topic = value();
    else if (f == "--dds-domain") a.domain = integer(0, 232);
    else if (f == "--config") a.config = value();
    else if (f == "--count") a.count = integer(1, 1L << 40);
    else if (f == "--timeout") {
      const std::string v = value();
      std::size_t used = 0;
      try {
        a.timeout_s = std::stod(v, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used == 0 || used != v.size() || !(a.timeout_s > 0.0)) throw std::invalid_argument("--timeout must be a number > 0");
    } else if (f == "--help" || f == "-h") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    } else {
      throw std::invalid_argument("unknown argument '" + f + "'");
    }
  }
  if (a.topic.empty()) throw std::invalid_argument("--topic is required");
  server::dds::validate_robot_name(a.robot_name);
  return a;
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  std::optional<detail::Topic> topic;
  try {
    args = parse(argc, argv);
    topic = detail::topic_from_leaf(args.topic);
    if (!topic) throw std::invalid_argument("--topic \"" + args.topic + "\": expected pose, odom, slip, state, cmd_vel or goal_pose");
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "dds_echo: %s\n%s", e.what(), kUsage);
    return 2;
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  const detail::TopicInfo& info = detail::topic_info(*topic);
  const std::string topic_name = server::dds::ros_topic_name(args.robot_name, info.leaf);
  try {
    detail::Participant p = detail::create_participant(static_cast<std::uint32_t>(args.domain), args.config);
    const dds_entity_t pp = p.participant.get();
    const dds_entity_t tp = dds_create_topic(pp, info.descriptor, topic_name.c_str(), nullptr, nullptr);
    if (tp < 0) throw server::dds::DdsError("cannot create topic " + topic_name + ": " + detail::retcode_text(tp));
    const detail::Qos q = detail::subscriber_qos(*topic);
    const dds_entity_t rd = dds_create_reader(pp, tp, q.get(), nullptr);
    if (rd < 0) throw server::dds::DdsError("cannot create a reader: " + detail::retcode_text(rd));
    const dds_entity_t ws = dds_create_waitset(pp);
    const dds_entity_t cond = dds_create_readcondition(rd, DDS_ANY_STATE);
    dds_waitset_attach(ws, cond, 0);

    const auto start = std::chrono::steady_clock::now();
    long printed = 0;
    while (g_signal == 0 && (args.count < 0 || printed < args.count)) {
      dds_duration_t wait = DDS_MSECS(100);
      if (args.timeout_s > 0.0) {
        const double left = args.timeout_s - std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        if (left <= 0.0) break;
        wait = std::min<dds_duration_t>(wait, static_cast<dds_duration_t>(left * 1e9) + 1);
      }
      dds_waitset_wait(ws, nullptr, 0, wait);
      void* samples[16] = {};
      dds_sample_info_t infos[16];
      const dds_return_t n = dds_take(rd, samples, infos, 16, 16);
      if (n < 0) throw server::dds::DdsError("take failed: " + detail::retcode_text(n));
      const dds_time_t received = dds_time();
      for (dds_return_t i = 0; i < n && (args.count < 0 || printed < args.count); ++i) {
        if (!infos[i].valid_data) continue;
        const nlohmann::json line = {{"topic", topic_name},
                                     {"type", info.ros_type},
                                     {"source_timestamp_ns", infos[i].source_timestamp},
                                     {"received_ns", received},
                                     {"data", detail::sample_to_json(*topic, samples[i])}};
        std::fputs((line.dump() + "\n").c_str(), stdout);
        std::fflush(stdout);
        ++printed;
      }
      if (n > 0) dds_return_loan(rd, samples, n);
    }
    if (args.count > 0 && printed < args.count) {
      std::fprintf(stderr, "dds_echo: %ld of %ld samples on %s before the time-out\n", printed, args.count,
                   topic_name.c_str());
      return 1;
    }
  } catch (const server::dds::DdsError& e) {
    std::fprintf(stderr, "dds_echo: DDS unavailable: %s\n", e.what());
    return 3;
  }
  return 0;
}
