// dds_bench: DDS bridge figures (issue 8, bench/RESULTS.md). Two roles, run as separate processes
// so the samples cross the loopback interface (participants in one process deliver locally):
//
//   dds_bench pub --robot-name NAME [--dds-domain N] [--rate-hz 30] [--seconds S]
//       a server::dds::Bridge over a StateBus into which fresh states are published at the rate
//       (stamp = the moment of StateBus::publish_state), i.e. robotd's publishing path without the
//       simulator.
//   dds_bench sub --robots A,B,C [--dds-domain N] [--seconds S] [--warmup-seconds 2]
//       one participant subscribed to rt/<robot>/pose and rt/<robot>/state of every robot; prints
//       one JSON object: per robot the pose/state counts, the gaps in state.seq (lost or skipped
//       states), and pose latency percentiles: header stamp -> received (publish into the StateBus
//       to the subscriber's take, the bridge's wake-up included) and source timestamp -> received
//       (dds_write to take). Both clocks are this host's system clock.
//
// Configure Cyclone with CYCLONEDDS_URI (bench/dds_bench.sh uses the loopback configuration).

#include <csignal>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "server/command_arbiter.hpp"
#include "server/dds/bridge.hpp"
#include "server/dds/detail/types.hpp"
#include "server/state_bus.hpp"

namespace {

namespace detail = server::dds::detail;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

volatile std::sig_atomic_t g_signal = 0;
extern "C" void on_signal(int s) { g_signal = s; }

api::Time steady_now() {
  return api::Time::from_ns(std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch()).count());
}

struct Args {
  std::string role;
  std::string robot_name = "bench";
  std::vector<std::string> robots;
  std::uint32_t domain = 0;
  double rate_hz = 30.0;
  double seconds = 30.0;
  double warmup_s = 2.0;
};

Args parse(int argc, char** argv) {
  Args a;
  if (argc < 2) throw std::invalid_argument("usage: dds_bench pub|sub [options] (see the file's comment)");
  a.role = argv[1];
  for (int i = 2; i < argc; ++i) {
    const std::string f = argv[i];
    if (i + 1 >= argc) throw std::invalid_argument(f + " needs a value");
    const std::string v = argv[++i];
    if (f == "--robot-name") a.robot_name = v;
    else if (f == "--robots") {
      std::istringstream in(v);
      for (std::string r; std::getline(in, r, ',');)
        if (!r.empty()) a.robots.push_back(r);
    } else if (f == "--dds-domain") a.domain = static_cast<std::uint32_t>(std::stoul(v));
    else if (f == "--rate-hz") a.rate_hz = std::stod(v);
    else if (f == "--seconds") a.seconds = std::stod(v);
    else if (f == "--warmup-seconds") a.warmup_s = std::stod(v);
    else throw std::invalid_argument("unknown argument " + f);
  }
  return a;
}

int run_pub(const Args& a) {
  server::StateBus bus;
  server::CommandArbiter arbiter({}, [](const server::ArbiterDecision&) {}, steady_now);
  server::dds::BridgeOptions o;
  o.domain_id = a.domain;
  o.robot_name = a.robot_name;
  o.clock = steady_now;
  server::dds::Bridge bridge(o, bus, arbiter, nullptr);
  const auto period = std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / a.rate_hz));
  const auto start = Clock::now();
  auto next = start;
  std::uint64_t n = 0;
  while (g_signal == 0 && Clock::now() - start < std::chrono::duration<double>(a.seconds)) {
    api::RobotState s;
    s.stamp = steady_now();
    s.pose.x = 0.01 * static_cast<double>(n);
    s.mode = api::RobotMode::kMoving;
    bus.publish_state(s);
    ++n;
    next += period;
    std::this_thread::sleep_until(next);
  }
  const auto c = bridge.counters();
  std::printf("{\"role\": \"pub\", \"states\": %llu, \"pose_published\": %llu, \"skipped\": %llu, \"write_errors\": %llu}\n",
              static_cast<unsigned long long>(n), static_cast<unsigned long long>(c.pose_published),
              static_cast<unsigned long long>(c.state_versions_skipped), static_cast<unsigned long long>(c.write_errors));
  return 0;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const auto k = static_cast<std::size_t>(std::ceil(p / 100.0 * static_cast<double>(v.size()))) - 1;
  return v[std::min(k, v.size() - 1)];
}

struct RobotStats {
  detail::Entity pose_topic, state_topic, pose_reader, state_reader;
  std::uint64_t poses = 0, states = 0, gaps = 0, lost_states = 0;
  std::uint64_t first_seq = 0, last_seq = 0;
  std::vector<double> stamp_ms, source_ms;
};

int run_sub(const Args& a) {
  if (a.robots.empty()) throw std::invalid_argument("sub needs --robots A,B,...");
  detail::Participant p = detail::create_participant(a.domain, "");
  std::map<std::string, RobotStats> robots;
  for (const auto& r : a.robots) {
    RobotStats& s = robots[r];
    const std::string pt = server::dds::ros_topic_name(r, "pose"), st = server::dds::ros_topic_name(r, "state");
    s.pose_topic = detail::Entity(dds_create_topic(p.participant.get(), detail::topic_info(detail::Topic::kPose).descriptor,
                                                   pt.c_str(), nullptr, nullptr));
    s.state_topic = detail::Entity(dds_create_topic(p.participant.get(), detail::topic_info(detail::Topic::kState).descriptor,
                                                    st.c_str(), nullptr, nullptr));
    const detail::Qos pq = detail::subscriber_qos(detail::Topic::kPose);
    // Volatile on state here: counting from the live stream, not the writer's history.
    const detail::Qos sq = detail::subscriber_qos(detail::Topic::kPose);
    s.pose_reader = detail::Entity(dds_create_reader(p.participant.get(), s.pose_topic.get(), pq.get(), nullptr));
    s.state_reader = detail::Entity(dds_create_reader(p.participant.get(), s.state_topic.get(), sq.get(), nullptr));
  }
  const dds_entity_t ws = dds_create_waitset(p.participant.get());
  for (auto& [name, s] : robots) {
    dds_waitset_attach(ws, dds_create_readcondition(s.pose_reader.get(), DDS_ANY_STATE), 0);
    dds_waitset_attach(ws, dds_create_readcondition(s.state_reader.get(), DDS_ANY_STATE), 0);
  }
  const auto start = Clock::now();
  const auto warm_end = start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(a.warmup_s));
  const auto end = warm_end + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(a.seconds));
  while (g_signal == 0 && Clock::now() < end) {
    dds_waitset_wait(ws, nullptr, 0, DDS_MSECS(100));
    const bool counting = Clock::now() >= warm_end;
    for (auto& [name, s] : robots) {
      void* samples[32] = {};
      dds_sample_info_t infos[32];
      dds_return_t n = dds_take(s.pose_reader.get(), samples, infos, 32, 32);
      const dds_time_t now = dds_time();
      for (dds_return_t i = 0; i < n; ++i) {
        if (!infos[i].valid_data || !counting) continue;
        const auto* m = static_cast<const detail::PoseStampedMsg*>(samples[i]);
        ++s.poses;
        s.stamp_ms.push_back(static_cast<double>(now - detail::from_ros_time(m->header.stamp)) * 1e-6);
        s.source_ms.push_back(static_cast<double>(now - infos[i].source_timestamp) * 1e-6);
      }
      if (n > 0) dds_return_loan(s.pose_reader.get(), samples, n);
      std::fill(std::begin(samples), std::end(samples), nullptr);
      n = dds_take(s.state_reader.get(), samples, infos, 32, 32);
      for (dds_return_t i = 0; i < n; ++i) {
        if (!infos[i].valid_data || !counting) continue;
        const auto* m = static_cast<const detail::RobotStateMsg*>(samples[i]);
        ++s.states;
        if (s.last_seq != 0 && m->seq != s.last_seq + 1) {
          ++s.gaps;
          if (m->seq > s.last_seq) s.lost_states += m->seq - s.last_seq - 1;
        }
        if (s.first_seq == 0) s.first_seq = m->seq;
        s.last_seq = m->seq;
      }
      if (n > 0) dds_return_loan(s.state_reader.get(), samples, n);
    }
  }
  json out = {{"role", "sub"}, {"seconds", a.seconds}, {"robots", json::object()}};
  for (auto& [name, s] : robots) {
    auto pct = [](const std::vector<double>& v) {
      return json{{"p50", percentile(v, 50)}, {"p99", percentile(v, 99)}, {"max", percentile(v, 100)}};
    };
    out["robots"][name] = {{"poses", s.poses},
                           {"states", s.states},
                           {"state_seq_first", s.first_seq},
                           {"state_seq_last", s.last_seq},
                           {"state_seq_gaps", s.gaps},
                           {"states_lost", s.lost_states},
                           {"pose_stamp_to_receive_ms", pct(s.stamp_ms)},
                           {"pose_write_to_receive_ms", pct(s.source_ms)}};
  }
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  try {
    const Args a = parse(argc, argv);
    if (a.role == "pub") return run_pub(a);
    if (a.role == "sub") return run_sub(a);
    throw std::invalid_argument("role must be pub or sub");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dds_bench: %s\n", e.what());
    return 2;
  }
}
