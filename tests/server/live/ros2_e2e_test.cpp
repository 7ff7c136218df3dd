// Done-means of issue 11, end to end: dds_play publishes a short simulated sequence (recorded
// here with sim::record_scenario) as the RealSense driver's ROS 2 topics on loopback; robotd's
// Daemon with the ros2 source tracks it with OMFF; the trajectory it serves (the StateBus's 10 Hz
// estimated series, GET /trajectory's) matches the same sequence run from the dataset source
// within 1 cm ATE. When dds_play ends, the stopped streams are reported (tracking "lost").

#include <gtest/gtest.h>
#include <fcntl.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "live_test_util.hpp"
#include "server/daemon/daemon.hpp"
#include "slam/eval/ate.hpp"

namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using server::daemon::Config;
using server::daemon::Daemon;
using server::daemon::SourceKind;
using live_test::loopback_uri;

constexpr double kSeconds = 6.0;  // recorded: enough for keyframes and a turn, short for the budget
// Slower than real time, so that OMFF keeps up with every frame on this loaded 2-core machine in
// both runs (at 1x it drops about half the frames, differently in each run).
constexpr double kRate = 0.4;

std::uint32_t test_domain() { return live_test::test_domain(9); }

std::vector<api::StampedPose> served_trajectory(Daemon& d, double shift_s) {
  std::vector<api::StampedPose> out;
  const auto slice = d.state_bus().trajectory_since(server::TrajectoryKind::kEstimated, 0);
  for (const auto& p : slice.points) {
    if (!out.empty() && p.t.ns() - static_cast<std::int64_t>(std::llround(shift_s * 1e9)) <= out.back().t.ns())
      continue;  // the 10 Hz sampler repeats an estimate that has not moved on
    api::StampedPose s;
    s.t = api::Time::from_ns(p.t.ns() - static_cast<std::int64_t>(std::llround(shift_s * 1e9)));
    s.p = {p.x, p.y, p.z};
    s.q_xyzw = {0.0, 0.0, std::sin(p.yaw / 2), std::cos(p.yaw / 2)};
    out.push_back(s);
  }
  return out;
}

// A value of one metrics line ("name{labels} value"), NaN when absent.
double metric(const std::string& text, const std::string& line_start) {
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);)
    if (line.rfind(line_start, 0) == 0) return std::stod(line.substr(line.rfind(' ') + 1));
  return std::nan("");
}

Config base_config() {
  Config c;
  c.pipeline = server::daemon::Pipeline::kOmff;
  c.nav_enabled = false;
  c.dds.enabled = false;  // no bridge; the ros2 source has its own participant
  c.api.token = "test";
  return c;
}

// Runs `args` to its end, its output in `log`; the exit status.
int run(const std::vector<std::string>& args, const fs::path& log) {
  const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  const pid_t pid = live_test::spawn(args, fd);
  ::close(fd);
  return pid > 0 ? live_test::wait_exit(pid) : -1;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(Ros2EndToEndTest, DdsPlayIntoTheRos2SourceTracksAsTheDatasetSourceDoes) {
  const fs::path dir = live_test::record("robotd_live_e2e_in_ge_quad", kSeconds);

  // 1. The dataset source.
  std::vector<api::StampedPose> reference;
  std::string dataset_metrics;
  {
    Config c = base_config();
    c.source.kind = SourceKind::kDataset;
    c.source.dataset_path = dir.string();
    c.source.replay_rate = kRate;
    Daemon d(c, live_test::stderr_logger());
    ASSERT_EQ(d.start(), "");
    std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<int>(kSeconds / kRate * 1000) + 1500));
    dataset_metrics = d.metrics_text();
    d.stop();
    reference = served_trajectory(d, 0.0);
  }
  ASSERT_GT(reference.size(), 30u);

  // 2. dds_play -> the ros2 source.
  const std::string name = "e2e_" + std::to_string(::getpid());
  std::vector<api::StampedPose> live;
  std::string live_metrics;
  {
    Config c = live_test::ros2_config(dir, name, test_domain());
    c.pipeline = server::daemon::Pipeline::kOmff;
    c.nav_enabled = false;
    // At 0.4x the recorded stamps fall behind the wall clock by 0.6 s a second.
    c.source.max_stamp_age_s = 60.0;
    Daemon d(c, live_test::stderr_logger());
    ASSERT_EQ(d.start(), "");
    const fs::path log = fs::temp_directory_path() / ("robotd_live_e2e_dds_play_" + std::to_string(::getpid()) + ".log");
    const int status = run({DDS_PLAY_BIN, dir.string(), "--rate", std::to_string(kRate), "--robot-name", name,
                            "--dds-domain", std::to_string(test_domain()), "--config", loopback_uri(),
                            "--wait-subscriber", "10"},
                           log);
    std::fprintf(stderr, "%s", slurp(log).c_str());
    EXPECT_EQ(status, 0);
    std::this_thread::sleep_for(1500ms);  // the pipeline drains; the streams time out
    live_metrics = d.metrics_text();
    EXPECT_EQ(d.state_bus().state().value.tracking, api::TrackingState::kLost);  // the streams stopped
    d.stop();
    const double offset_s = metric(live_metrics, "robotd_source_clock_offset_seconds");
    ASSERT_TRUE(std::isfinite(offset_s));
    // dds_play stamps Unix time from its start plus the recorded spacing; the dataset's first
    // stamp and dds_play's start are in its log. Back onto the dataset's time base:
    // t_dataset = t_robotd - offset - unix_start + first_stamp.
    const std::string out = slurp(log);
    const auto first = out.find("first stamp ");
    const auto unix_at = out.find("published as Unix ");
    ASSERT_NE(first, std::string::npos);
    ASSERT_NE(unix_at, std::string::npos);
    const double t0 = std::stod(out.substr(first + 12));
    const double unix0 = std::stod(out.substr(unix_at + 18));
    live = served_trajectory(d, offset_s + unix0 - t0);
  }
  std::fprintf(stderr, "dataset source metrics:\n%s\nros2 source metrics:\n%s\n", dataset_metrics.c_str(),
               live_metrics.c_str());
  ASSERT_GT(live.size(), 30u);
  const double dropped_dataset = metric(dataset_metrics, "robotd_slam_frames_dropped_total");
  const double dropped_live = metric(live_metrics, "robotd_slam_frames_dropped_total");
  std::fprintf(stderr, "frames dropped by the tracker: dataset source %g, ros2 source %g (of 180)\n", dropped_dataset,
               dropped_live);
  EXPECT_EQ(metric(live_metrics, R"(robotd_source_rejected_total{source="ros2",stream="color",reason="encoding"})"), 0.0);

  slam::eval::AteOptions o;
  o.max_difference_s = 0.02;
  const slam::eval::AteResult ate = slam::eval::evaluate_ate(reference, live, o);
  std::fprintf(stderr, "ros2 source vs dataset source: ATE %.4f m (max %.4f m) over %zu pairs (%zu and %zu poses)\n",
               ate.error_m.rmse, ate.error_m.max, ate.pairs.size(), reference.size(), live.size());
  EXPECT_GT(ate.pairs.size(), 20u);
  EXPECT_LT(ate.error_m.rmse, 0.01);
}

// A flood faster than the engine: dds_play at 8x (as fast as it decodes the PNGs, several times
// what OMFF takes on this machine). The frames the tracker cannot take are dropped, counted, and
// shown with the image streams' health in /metrics (reason "engine_behind"), as many as the SLAM
// thread counted.
TEST(Ros2EndToEndTest, AFloodFasterThanTheEngineShowsDroppedFramesOnTheImageStreams) {
  const fs::path dir = live_test::record("robotd_live_e2e_in_ge_quad", kSeconds);
  const std::string name = "flood_" + std::to_string(::getpid());
  Config c = live_test::ros2_config(dir, name, live_test::test_domain(13));
  c.pipeline = server::daemon::Pipeline::kOmff;
  c.nav_enabled = false;
  c.source.max_stamp_lead_s = 60.0;  // at 8x the stamps (the recorded spacing) run ahead of the clock
  Daemon d(c, live_test::stderr_logger());
  ASSERT_EQ(d.start(), "");
  const fs::path log = fs::temp_directory_path() / ("robotd_live_flood_dds_play_" + std::to_string(::getpid()) + ".log");
  const int status = run({DDS_PLAY_BIN, dir.string(), "--rate", "8", "--robot-name", name, "--dds-domain",
                          std::to_string(live_test::test_domain(13)), "--config", loopback_uri(), "--wait-subscriber", "10"},
                         log);
  EXPECT_EQ(status, 0) << slurp(log);
  std::this_thread::sleep_for(1000ms);  // the SLAM thread drains
  const std::string m = d.metrics_text();
  d.stop();
  const double behind_color =
      metric(m, R"(robotd_source_dropped_total{source="ros2",stream="color",reason="engine_behind"})");
  const double behind_depth =
      metric(m, R"(robotd_source_dropped_total{source="ros2",stream="depth",reason="engine_behind"})");
  const double dropped = metric(m, "robotd_slam_frames_dropped_total");
  const double accepted = metric(m, R"(robotd_source_accepted_total{source="ros2",stream="color"})");
  std::fprintf(stderr, "flood: %g frames handed to the SLAM thread, %g dropped there (engine behind)\n", accepted, dropped);
  EXPECT_GT(behind_color, 0.0) << m;
  EXPECT_EQ(behind_color, dropped);
  EXPECT_EQ(behind_depth, dropped);
  EXPECT_GT(accepted, behind_color);  // the tracker took some
  // What did not reach robotd (on a loaded machine the writer's keep-last history can move on
  // before the reader acknowledged) is counted "missing", never more than dds_play published
  // and robotd did not receive (the first 8 spacings and a loss at the very end are not counted).
  const std::string out = slurp(log);
  const auto at = out.find("dds_play: published ");
  ASSERT_NE(at, std::string::npos) << out;
  const double published = std::stod(out.substr(at + 20));
  const double received = metric(m, R"(robotd_source_received_total{source="ros2",stream="color"})");
  const double missing = metric(m, R"(robotd_source_dropped_total{source="ros2",stream="color",reason="missing"})");
  std::fprintf(stderr, "flood: dds_play published %g frames, robotd received %g color images, %g counted missing\n",
               published, received, missing);
  EXPECT_LE(missing, published - received);
}

}  // namespace

namespace {

TEST(DdsPlayTest, BadCommandLinesAndMissingDatasetsAreClearErrors) {
  const fs::path log = fs::temp_directory_path() / ("robotd_dds_play_cli_" + std::to_string(::getpid()) + ".log");
  EXPECT_EQ(run({DDS_PLAY_BIN}, log), 2);
  EXPECT_NE(slurp(log).find("DATASET_DIR is required"), std::string::npos);
  EXPECT_EQ(run({DDS_PLAY_BIN, "/tmp", "--rate", "0"}, log), 2);
  EXPECT_EQ(run({DDS_PLAY_BIN, "/tmp", "--depth-encoding", "8UC1"}, log), 2);
  EXPECT_EQ(run({DDS_PLAY_BIN, "/tmp", "--robot-name", "9bad"}, log), 2);
  EXPECT_EQ(run({DDS_PLAY_BIN, "/nonexistent/robotd_dataset"}, log), 3);
  EXPECT_NE(slurp(log).find("dds_play: "), std::string::npos);
}

}  // namespace
