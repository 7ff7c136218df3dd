#include "slam/eval/slip.hpp"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "eval_test_util.hpp"
#include "slam/eval/error.hpp"
#include "slam/eval/plot.hpp"

namespace slam::eval {
namespace {

using testing::read_text;
using testing::TempDir;
using testing::xml_problem;
using Wheel = api::SlipInterval::Wheel;

api::SlipInterval slip(double t0, double t1, Wheel w = Wheel::kBoth) {
  return {api::Time::from_seconds(t0), api::Time::from_seconds(t1), w};
}

TEST(SlipScoreTest, KnownAnswerDetectedLateMissedAndFalse) {
  const std::vector<api::SlipInterval> truth = {slip(20, 21, Wheel::kRight), slip(10, 11, Wheel::kLeft),
                                                slip(30, 31, Wheel::kBoth)};
  const std::vector<api::SlipInterval> detected = {slip(40, 40.5, Wheel::kLeft), slip(10.2, 10.9, Wheel::kLeft),
                                                   slip(20.5, 21.5, Wheel::kBoth)};
  const SlipScore s = score_slip(truth, detected);
  ASSERT_EQ(s.truth.size(), 3u);
  EXPECT_EQ(s.detected_intervals, 3u);
  // Sorted by start.
  EXPECT_EQ(s.truth[0].truth.t_start, api::Time::from_seconds(10));
  EXPECT_TRUE(s.truth[0].detected);
  EXPECT_NEAR(*s.truth[0].latency_s, 0.2, 1e-9);
  EXPECT_TRUE(s.truth[0].on_time);
  EXPECT_EQ(*s.truth[0].detected_wheel, Wheel::kLeft);
  EXPECT_TRUE(s.truth[1].detected);
  EXPECT_NEAR(*s.truth[1].latency_s, 0.5, 1e-9);
  EXPECT_FALSE(s.truth[1].on_time);  // 0.5 s > the 0.3 s default
  EXPECT_EQ(*s.truth[1].detected_wheel, Wheel::kBoth);
  EXPECT_FALSE(s.truth[2].detected);
  EXPECT_FALSE(s.truth[2].latency_s.has_value());
  EXPECT_EQ(s.detected, 2u);
  EXPECT_EQ(s.on_time, 1u);
  ASSERT_EQ(s.false_detections.size(), 1u);
  EXPECT_EQ(s.false_detections[0].t_start, api::Time::from_seconds(40));
  EXPECT_NEAR(*s.mean_latency_s, 0.35, 1e-9);
  EXPECT_NEAR(*s.max_latency_s, 0.5, 1e-9);
}

TEST(SlipScoreTest, ToleranceDecidesWhetherANearbyDetectionMatches) {
  const std::vector<api::SlipInterval> truth = {slip(10, 11)};
  // Starts 0.3 s early and reaches into the slip: matched, negative latency.
  auto s = score_slip(truth, std::vector{slip(9.7, 10.1)});
  ASSERT_TRUE(s.truth[0].detected);
  EXPECT_NEAR(*s.truth[0].latency_s, -0.3, 1e-9);
  EXPECT_TRUE(s.truth[0].on_time);
  // Ends 0.6 s before the slip: outside the 0.5 s tolerance, a false detection.
  s = score_slip(truth, std::vector{slip(8.0, 9.4)});
  EXPECT_FALSE(s.truth[0].detected);
  EXPECT_EQ(s.false_detections.size(), 1u);
  // With a 1 s tolerance the same detection matches.
  SlipScoreOptions wide;
  wide.match_tolerance_s = 1.0;
  s = score_slip(truth, std::vector{slip(8.0, 9.4)}, wide);
  EXPECT_TRUE(s.truth[0].detected);
  EXPECT_NEAR(*s.truth[0].latency_s, -2.0, 1e-9);
  EXPECT_TRUE(s.false_detections.empty());
  // Starting 0.4 s after the end still matches (late, within the tolerance).
  s = score_slip(truth, std::vector{slip(11.4, 11.6)});
  EXPECT_TRUE(s.truth[0].detected);
  EXPECT_NEAR(*s.truth[0].latency_s, 1.4, 1e-9);
  EXPECT_FALSE(s.truth[0].on_time);
}

TEST(SlipScoreTest, EarliestOfSeveralDetectionsGivesTheLatencyAndNoneIsFalse) {
  const std::vector<api::SlipInterval> truth = {slip(10, 12), slip(12.2, 13)};
  const std::vector<api::SlipInterval> detected = {slip(11.0, 11.5), slip(10.25, 10.5), slip(11.9, 12.3)};
  const SlipScore s = score_slip(truth, detected);
  EXPECT_NEAR(*s.truth[0].latency_s, 0.25, 1e-9);
  // The detection [11.9, 12.3] overlaps both; for the second it is the earliest match.
  ASSERT_TRUE(s.truth[1].detected);
  EXPECT_NEAR(*s.truth[1].latency_s, -0.3, 1e-9);
  EXPECT_TRUE(s.false_detections.empty());
  EXPECT_EQ(s.on_time, 2u);
}

TEST(SlipScoreTest, WithoutTruthEveryDetectionIsFalseAndWithoutDetectionsEveryTruthIsMissed) {
  auto s = score_slip({}, std::vector{slip(1, 2), slip(5, 6)});
  EXPECT_EQ(s.false_detections.size(), 2u);
  EXPECT_EQ(s.detected, 0u);
  EXPECT_FALSE(s.mean_latency_s.has_value());
  s = score_slip(std::vector{slip(1, 2)}, {});
  EXPECT_EQ(s.detected, 0u);
  EXPECT_TRUE(s.false_detections.empty());
  const auto j = nlohmann::json::parse(format_slip_json(s));
  EXPECT_TRUE(j["mean_latency_s"].is_null());
  EXPECT_EQ(j["true_intervals"], 1);
  EXPECT_EQ(j["intervals"][0]["detected"], false);
  EXPECT_TRUE(j["intervals"][0]["latency_s"].is_null());
}

TEST(SlipScoreTest, JsonCarriesTheCountsLatenciesAndFalseDetections) {
  const SlipScore s = score_slip(std::vector{slip(10, 11, Wheel::kLeft), slip(20, 21)},
                                 std::vector{slip(10.1, 10.6, Wheel::kRight), slip(50, 51, Wheel::kLeft)});
  const auto j = nlohmann::json::parse(format_slip_json(s));
  EXPECT_EQ(j["true_intervals"], 2);
  EXPECT_EQ(j["detected_intervals"], 2);
  EXPECT_EQ(j["detected"], 1);
  EXPECT_EQ(j["on_time"], 1);
  EXPECT_EQ(j["false_detections"], 1);
  EXPECT_NEAR(j["mean_latency_s"].get<double>(), 0.1, 1e-9);
  EXPECT_EQ(j["intervals"][0]["wheel"], "left");
  EXPECT_EQ(j["intervals"][0]["detected_wheel"], "right");
  EXPECT_NEAR(j["intervals"][0]["latency_s"].get<double>(), 0.1, 1e-9);
  EXPECT_EQ(j["intervals"][1]["detected"], false);
  EXPECT_NEAR(j["false"][0]["t_start"].get<double>(), 50.0, 1e-9);
  EXPECT_EQ(j["options"]["max_latency_s"], 0.3);
}

TEST(SlipScoreTest, InvalidIntervalsAndOptionsThrow) {
  EXPECT_THROW(score_slip(std::vector{slip(2, 1)}, {}), EvalError);
  EXPECT_THROW(score_slip({}, std::vector{slip(2, 1)}), EvalError);
  SlipScoreOptions bad;
  bad.match_tolerance_s = -0.1;
  EXPECT_THROW(score_slip({}, {}, bad), EvalError);
  bad = {};
  bad.max_latency_s = std::nan("");
  EXPECT_THROW(score_slip({}, {}, bad), EvalError);
}

constexpr const char* kCsvHeader =
    "t,state,slip_factor,slipping,yaw_rate_diff_radps,frame_ms,points,lines,planes,point_matches,"
    "line_matches,plane_matches,manhattan,keyframe,relocalized,issues\n";

/// A synthetic --estimates-out series at 30 Hz over [1, 21) s: phi_k drops to 0 during
/// [5, 6] and [12, 13] with a yaw-rate difference of 0.4 rad/s there, else 0.01.
std::string synthetic_csv() {
  std::string s = kCsvHeader;
  for (int i = 0; i < 600; ++i) {
    const double t = 1.0 + i / 30.0;
    const bool slipping = (t >= 5 && t <= 6) || (t >= 12 && t <= 13);
    char line[256];
    std::snprintf(line, sizeof line, "%.9f,tracking,%g,%d,%g,5.0,150,0,0,120,0,0,0,0,0,%s\n", t,
                  slipping ? 0.0 : 1.0, slipping ? 1 : 0, slipping ? 0.4 : 0.01, i == 3 ? "few_features|imu_gap" : "");
    s += line;
  }
  return s;
}

void write_file(const std::filesystem::path& p, const std::string& text) {
  std::ofstream f(p, std::ios::binary);
  f << text;
}

TEST(EstimatesCsvTest, ReadsTheColumnsSlamRunWrites) {
  TempDir dir;
  write_file(dir / "e.csv", synthetic_csv());
  const auto rows = read_estimates_csv(dir / "e.csv");
  ASSERT_EQ(rows.size(), 600u);
  EXPECT_EQ(rows[0].t, api::Time::from_seconds(1.0));
  EXPECT_EQ(rows[0].state, "tracking");
  EXPECT_DOUBLE_EQ(rows[0].slip_factor, 1.0);
  EXPECT_DOUBLE_EQ(rows[0].yaw_rate_diff_radps, 0.01);
  EXPECT_FALSE(rows[0].slipping);
  const auto& in_slip = rows[static_cast<std::size_t>((5.5 - 1.0) * 30)];
  EXPECT_DOUBLE_EQ(in_slip.slip_factor, 0.0);
  EXPECT_TRUE(in_slip.slipping);
  EXPECT_DOUBLE_EQ(in_slip.yaw_rate_diff_radps, 0.4);
}

TEST(EstimatesCsvTest, MissingColumnOrBadValueNamesFileAndLine) {
  TempDir dir;
  write_file(dir / "a.csv", "t,state,slipping\n1.0,tracking,0\n");
  try {
    read_estimates_csv(dir / "a.csv");
    FAIL() << "no exception";
  } catch (const EvalError& e) {
    EXPECT_NE(std::string(e.what()).find("a.csv:1:"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("slip_factor"), std::string::npos) << e.what();
  }
  write_file(dir / "b.csv", std::string("t,slip_factor,yaw_rate_diff_radps\n1.0,1,0\n1.1,x,0\n"));
  try {
    read_estimates_csv(dir / "b.csv");
    FAIL() << "no exception";
  } catch (const EvalError& e) {
    EXPECT_NE(std::string(e.what()).find("b.csv:3:"), std::string::npos) << e.what();
  }
  write_file(dir / "c.csv", std::string("t,slip_factor,yaw_rate_diff_radps\n1.0,1\n"));
  EXPECT_THROW(read_estimates_csv(dir / "c.csv"), EvalError);
  EXPECT_THROW(read_estimates_csv(dir / "missing.csv"), EvalError);
}

/// The points of the polyline with this class (pixels).
std::vector<Eigen::Vector2d> polyline(const std::string& svg, const std::string& cls) {
  const std::size_t tag = svg.find("<polyline class=\"" + cls + "\"");
  if (tag == std::string::npos) return {};
  const std::size_t first = svg.find(" points=\"", tag) + 9;
  std::istringstream in(svg.substr(first, svg.find('"', first) - first));
  std::vector<Eigen::Vector2d> out;
  std::string pair;
  while (in >> pair) {
    const auto comma = pair.find(',');
    out.emplace_back(std::stod(pair.substr(0, comma)), std::stod(pair.substr(comma + 1)));
  }
  return out;
}

/// x and width of the <rect>s inside the <g> with this class.
std::vector<std::pair<double, double>> rects(const std::string& svg, const std::string& cls) {
  std::vector<std::pair<double, double>> out;
  const std::size_t g = svg.find("<g class=\"" + cls + "\"");
  if (g == std::string::npos) return out;
  const std::size_t end = svg.find("</g>", g);
  for (std::size_t r = svg.find("<rect x=\"", g); r < end; r = svg.find("<rect x=\"", r + 1)) {
    const double x = std::stod(svg.substr(r + 9));
    const std::size_t w = svg.find("width=\"", r);
    out.emplace_back(x, std::stod(svg.substr(w + 7)));
  }
  return out;
}

TEST(SlipPlotTest, ShadesTrueSlipsWherePhiDropsAndDrawsDetections) {
  TempDir dir;
  write_file(dir / "e.csv", synthetic_csv());
  const auto rows = read_estimates_csv(dir / "e.csv");
  const std::vector<api::SlipInterval> truth = {slip(5, 6, Wheel::kLeft), slip(12, 13, Wheel::kRight)};
  const std::vector<api::SlipInterval> detected = {slip(5.1, 6.0)};
  SlipPlotOptions options;
  options.threshold_radps = 0.1;
  options.title = "in_sp_slip <synthetic>";
  const std::string svg = render_slip_svg(rows, truth, detected, options);
  EXPECT_EQ(xml_problem(svg), "");
  EXPECT_NE(svg.find("in_sp_slip &lt;synthetic&gt;"), std::string::npos);

  // Two shaded boxes per true interval (one per panel), one detection bar.
  const auto shaded = rects(svg, "true-slips");
  ASSERT_EQ(shaded.size(), 4u);
  ASSERT_EQ(rects(svg, "detected-slips").size(), 1u);
  EXPECT_LT(shaded[0].first, shaded[2].first);  // [5, 6] left of [12, 13]
  // The time axis is linear: the 1 s intervals have the same width.
  EXPECT_NEAR(shaded[0].second, shaded[2].second, 0.2);

  // Every point where phi_k is at its lowest (0, the largest pixel y) lies in a shaded box;
  // every point at phi = 1 lies outside both.
  const auto phi = polyline(svg, "slip-factor");
  ASSERT_GT(phi.size(), 10u);
  double max_y = 0, min_y = 1e9;
  for (const auto& p : phi) {
    max_y = std::max(max_y, p.y());
    min_y = std::min(min_y, p.y());
  }
  ASSERT_GT(max_y - min_y, 50.0);
  const auto inside = [&](double x) {
    for (std::size_t k = 0; k < shaded.size(); k += 2) {
      if (x >= shaded[k].first - 0.11 && x <= shaded[k].first + shaded[k].second + 0.11) return true;
    }
    return false;
  };
  for (const auto& p : phi) {
    if (p.y() > max_y - 0.5) {
      EXPECT_TRUE(inside(p.x())) << p.x();
    }
    if (p.y() < min_y + 0.5) {
      EXPECT_FALSE(inside(p.x())) << p.x();
    }
  }
  // The yaw-rate difference is drawn too, and spikes where the slips are (smaller pixel y).
  const auto diff = polyline(svg, "yaw-rate-diff");
  ASSERT_GT(diff.size(), 10u);
  const auto top = std::min_element(diff.begin(), diff.end(), [](auto& a, auto& b) { return a.y() < b.y(); });
  EXPECT_TRUE(inside(top->x()));
  // The threshold lines are there.
  EXPECT_NE(svg.find("class=\"threshold\""), std::string::npos);
}

TEST(SlipPlotTest, EmptyInputStillGivesAWellFormedDocument) {
  const std::string svg = render_slip_svg({}, {}, {});
  EXPECT_EQ(xml_problem(svg), "");
  EXPECT_NE(svg.find("0 estimates"), std::string::npos);
}

int run(const std::string& cmd) {
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(SlipEvalCliTest, ScoreJsonAndPlotAndUsageErrors) {
  TempDir dir;
  write_file(dir / "true.txt", "# t_start t_end wheel\n10.0 11.0 left\n20.0 21.0 right\n");
  write_file(dir / "det.txt", "# t_start t_end wheel\n10.25 10.8 left\n35.0 35.5 both\n");
  write_file(dir / "e.csv", synthetic_csv());
  const std::string bin = SLIP_EVAL_BIN;
  const std::string d = (dir / "true.txt").parent_path().string();
  ASSERT_EQ(run("'" + bin + "' score '" + d + "/true.txt' '" + d + "/det.txt' --json > '" + d + "/s.json'"), 0);
  const auto j = nlohmann::json::parse(read_text(dir / "s.json"));
  EXPECT_EQ(j["detected"], 1);
  EXPECT_EQ(j["false_detections"], 1);
  EXPECT_NEAR(j["intervals"][0]["latency_s"].get<double>(), 0.25, 1e-9);
  ASSERT_EQ(run("'" + bin + "' plot '" + d + "/e.csv' --truth '" + d + "/true.txt' --detected '" + d +
                "/det.txt' --threshold 0.1 --out '" + d + "/p.svg' > /dev/null"),
            0);
  EXPECT_EQ(xml_problem(read_text(dir / "p.svg")), "");
  EXPECT_EQ(run("'" + bin + "' plot '" + d + "/e.csv' 2> /dev/null"), 2);  // no --out
  EXPECT_EQ(run("'" + bin + "' frobnicate 2> /dev/null"), 2);
  EXPECT_EQ(run("'" + bin + "' score '" + d + "/missing.txt' '" + d + "/det.txt' 2> /dev/null"), 1);
}

}  // namespace
}  // namespace slam::eval

namespace slam::eval {
namespace {

// A wheels-only dataset in `data`: an empty calibration (the defaults) and wheel samples at
// 100 Hz from 1 s on, both wheels turning (5 and 6 rad over the first second).
std::filesystem::path write_wheels_dataset(const std::filesystem::path& data, int samples) {
  std::filesystem::create_directories(data);
  write_file(data / "calibration.json", "{}\n");
  std::string wheels = "# timestamp left right\n";
  for (int i = 0; i < samples; ++i) {
    char line[96];
    std::snprintf(line, sizeof line, "%.9f %.6f %.6f\n", 1.0 + 0.01 * i, 0.05 * i, 0.06 * i);
    wheels += line;
  }
  write_file(data / "wheels.txt", wheels);
  return data;
}

// The contract between slam_run --estimates-out and read_estimates_csv: a tiny wheels-only
// dataset through the odometry pipeline gives one readable row per estimate.
TEST(SlipEvalCliTest, SlamRunEstimatesOutIsReadableByTheSlipPlotReader) {
  TempDir dir;
  const auto data = write_wheels_dataset(dir / "data", 101);
  const std::string cmd = std::string("'") + SLAM_RUN_BIN + "' --dataset '" + data.string() +
                          "' --pipeline wheels --out '" + (dir / "t.txt").string() + "' --estimates-out '" +
                          (dir / "e.csv").string() + "' > /dev/null";
  ASSERT_EQ(run(cmd), 0);
  const auto rows = read_estimates_csv(dir / "e.csv");
  ASSERT_EQ(rows.size(), 101u);
  EXPECT_EQ(rows.front().t, api::Time::from_seconds(1.0));
  EXPECT_EQ(rows.back().t, api::Time::from_seconds(2.0));
  EXPECT_EQ(rows.back().state, "tracking");
  EXPECT_DOUBLE_EQ(rows.back().slip_factor, 1.0);  // the wheels pipeline has no slip detector
  const std::string text = read_text(dir / "e.csv");
  EXPECT_EQ(text.substr(0, text.find('\n') + 1),
            "t,state,slip_factor,slipping,yaw_rate_diff_radps,frame_ms,points,lines,planes,point_matches,"
            "line_matches,plane_matches,manhattan,keyframe,relocalized,issues,x_m,y_m,z_m\n");
  // The last row's position: both wheels turned 5 and 6 rad on the default 0.0825 m wheels, so
  // the body moved forward (x) and turned left (y > 0).
  const std::string last = text.substr(text.rfind('\n', text.size() - 2) + 1);
  double x = 0, y = 0, z = 0;
  std::size_t comma = last.size();
  for (int k = 0; k < 3; ++k) comma = last.rfind(',', comma - 1);
  ASSERT_NE(comma, std::string::npos) << last;
  ASSERT_EQ(std::sscanf(last.c_str() + comma + 1, "%lf,%lf,%lf", &x, &y, &z), 3) << last;
  EXPECT_GT(x, 0.3);
  EXPECT_GT(y, 0.0);
  EXPECT_NEAR(z, 0.0, 1e-9);
}

}  // namespace
}  // namespace slam::eval

namespace slam::eval {
namespace {

// slam_run --cover: a malformed interval is a usage error (exit 2) naming the option, never a
// crash or a silent run; a good one puts the "cover" object into the stats (here on a
// wheels-only dataset, whose estimates the cover does not blind: they keep tracking).
TEST(SlamRunCoverTest, BadIntervalsAreUsageErrorsAndAGoodOneIsReported) {
  TempDir dir;
  const auto data = write_wheels_dataset(dir / "data", 101);
  const std::string base = std::string("'") + SLAM_RUN_BIN + "' --dataset '" + data.string() +
                           "' --pipeline wheels --out '" + (dir / "t.txt").string() + "' --stats '" +
                           (dir / "s.json").string() + "'";
  for (const char* bad : {"1.5", "1.5:", ":1.5", "2:1", "1:1", "a:b", "1:2x", "nan:2", "1:inf", ""}) {
    const auto err = dir / "err.txt";
    EXPECT_EQ(run(base + " --cover '" + bad + "' > /dev/null 2> '" + err.string() + "'"), 2) << bad;
    EXPECT_NE(read_text(err).find("--cover takes T0:T1"), std::string::npos) << bad << ": " << read_text(err);
  }
  EXPECT_EQ(run(base + " --cover > /dev/null 2>&1"), 2);  // no value
  ASSERT_EQ(run(base + " --cover 1.2:1.5 > /dev/null"), 0);
  const auto j = nlohmann::json::parse(read_text(dir / "s.json"));
  ASSERT_TRUE(j.contains("cover")) << j.dump();
  EXPECT_DOUBLE_EQ(j["cover"]["from_s"].get<double>(), 1.2);
  EXPECT_DOUBLE_EQ(j["cover"]["to_s"].get<double>(), 1.5);
  EXPECT_GT(j["cover"]["estimates_covered"].get<double>(), 20.0);  // one per wheel sample in (1.2, 1.5)
  EXPECT_NEAR(j["cover"]["first_tracking_after_s"].get<double>(), 0.0, 1e-9);
  EXPECT_TRUE(j["cover"]["first_relocalized_after_s"].is_null());  // never lost, never relocalized
}

// slam_run --level-start: on or off (a usage error otherwise), said in the stats.
TEST(SlamRunLevelStartTest, TakesOnOrOffAndTheStatsSayWhich) {
  TempDir dir;
  const auto data = write_wheels_dataset(dir / "data", 21);
  const std::string base = std::string("'") + SLAM_RUN_BIN + "' --dataset '" + data.string() +
                           "' --pipeline wheels --out '" + (dir / "t.txt").string() + "' --stats '" +
                           (dir / "s.json").string() + "'";
  const auto err = dir / "err.txt";
  EXPECT_EQ(run(base + " --level-start yes > /dev/null 2> '" + err.string() + "'"), 2);
  EXPECT_NE(read_text(err).find("--level-start takes on or off"), std::string::npos) << read_text(err);
  for (const char* v : {"off", "on"}) {
    ASSERT_EQ(run(base + " --level-start " + v + " > /dev/null"), 0) << v;
    EXPECT_EQ(nlohmann::json::parse(read_text(dir / "s.json"))["level_start"], v);
  }
}

}  // namespace
}  // namespace slam::eval
