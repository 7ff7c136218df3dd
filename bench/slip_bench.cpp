// Slip detector on recorded datasets: runs slam::odometry::SlipDetector over wheels.txt and
// imu.txt, matches its events against slip.txt and prints the detection latencies and the false
// alarms. Optionally writes the per-sample trace (t, encoder and gyro yaw rates, difference,
// phi, slipping) for the plot of the paper's Fig. 8 (`slip_eval plot TRACE.csv --out F.svg`).
//
//   slip_bench DATASET... [--beta B] [--chi C] [--window W] [--agree A] [--hold H]
//              [--trace FILE.csv] [--slip-out SLIP.txt]
//
// Exit status 0 when every slip.txt interval is detected within --max-latency (0.3 s) and no
// event falls outside every true interval; 1 otherwise; 2 on bad usage or unreadable input.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "slam/io/calibration_file.hpp"
#include "slam/io/sensor_files.hpp"
#include "slam/odometry/slip_detector.hpp"

namespace {

struct Args {
  std::vector<std::string> datasets;
  slam::odometry::SlipDetectorOptions base;
  bool beta_set = false, chi_set = false, window_set = false, agree_set = false, hold_set = false;
  double max_latency_s = 0.3;
  std::string trace, slip_out;
};

struct Result {
  int truth = 0, detected_in_time = 0, false_alarms = 0;
  std::vector<double> latencies;
};

Result run(const std::string& dir, const Args& args) {
  const std::filesystem::path root(dir);
  api::Calibration cal;
  if (std::filesystem::exists(root / "calibration.json")) {
    cal = slam::io::read_calibration_json(root / "calibration.json");
  }
  slam::odometry::SlipDetectorOptions o = slam::odometry::SlipDetectorOptions::from_calibration(cal);
  if (args.beta_set) o.beta_radps = args.base.beta_radps;
  if (args.chi_set) o.chi_per_s = args.base.chi_per_s;
  if (args.window_set) o.window_s = args.base.window_s;
  if (args.agree_set) o.agree_ratio = args.base.agree_ratio;
  if (args.hold_set) o.recovery_hold_s = args.base.recovery_hold_s;

  std::ofstream trace;
  if (!args.trace.empty()) {
    const std::string name = args.datasets.size() > 1 ? args.trace + "." + root.filename().string()
                                                      : args.trace;
    trace.open(name);
    // Column names as slam_run --estimates-out, so that slip_eval plot draws it.
    trace << "t,encoder_yaw_rate_radps,gyro_yaw_rate_radps,yaw_rate_diff_radps,slip_factor,"
             "slipping,status\n";
  }
  std::vector<api::Time> starts;  // detection times (the update that opened an event)
  slam::odometry::SlipDetector detector(o, [&](const slam::odometry::SlipUpdate& u) {
    if (u.slip_started) starts.push_back(u.t);
    if (trace.is_open()) {
      trace << u.t.to_string() << ',' << u.encoder_yaw_rate_radps << ',' << u.gyro_yaw_rate_radps
            << ',' << u.yaw_rate_diff_radps << ',' << u.phi << ',' << (u.slipping ? 1 : 0) << ','
            << slam::odometry::to_string(u.twist.status) << '\n';
    }
  });

  slam::io::WheelReaderOptions wo;
  wo.encoder_ticks_per_rev = cal.encoder_ticks_per_rev;
  slam::io::WheelReader wheels(root / "wheels.txt", wo);
  slam::io::ImuReader imu(root / "imu.txt");
  std::optional<api::WheelSample> w = wheels.next();
  std::optional<api::ImuSample> g = imu.next();
  while (w || g) {  // time order, IMU first at equal stamps (as DatasetPlayer)
    if (g && (!w || g->t <= w->t)) {
      detector.push(*g);
      g = imu.next();
    } else {
      detector.push(*w);
      w = wheels.next();
    }
  }
  detector.finish();

  std::vector<api::SlipInterval> truth;
  if (std::filesystem::exists(root / "slip.txt")) {
    truth = slam::io::read_slip_intervals(root / "slip.txt");
  }
  Result r;
  r.truth = static_cast<int>(truth.size());
  std::printf("%s: beta %.3f rad/s, chi %.1f /s, window %.3f s, agree %.2f, hold %.2f s, gyro bias z %.5f rad/s\n",
              dir.c_str(), o.beta_radps, o.chi_per_s, o.window_s, o.agree_ratio,
              o.recovery_hold_s, detector.gyro_bias_z_radps());
  for (const api::SlipInterval& s : truth) {
    std::optional<double> latency;
    for (const api::Time& t : starts) {
      const double d = api::seconds_between(t, s.t_start);
      if (d >= -0.05 && t <= s.t_end) {
        latency = d;
        break;
      }
    }
    std::printf("  true %s .. %s %-5s: %s", s.t_start.to_string().c_str(),
                s.t_end.to_string().c_str(), slam::io::to_string(s.wheel).c_str(),
                latency ? "" : "MISSED\n");
    if (latency) {
      std::printf("detected after %.3f s%s\n", *latency,
                  *latency <= args.max_latency_s ? "" : " (TOO LATE)");
      r.latencies.push_back(*latency);
      if (*latency <= args.max_latency_s) ++r.detected_in_time;
    }
  }
  for (const slam::SlipEvent& e : detector.events()) {
    bool overlaps = false;
    for (const api::SlipInterval& s : truth) {
      overlaps |= e.t_start <= s.t_end && e.t_end >= s.t_start;
    }
    std::printf("  event %s .. %s %-5s peak %+.3f rad/s%s\n", e.t_start.to_string().c_str(),
                e.t_end.to_string().c_str(), slam::io::to_string(e.wheel).c_str(),
                e.peak_yaw_rate_diff_radps, overlaps ? "" : "  FALSE ALARM");
    if (!overlaps) ++r.false_alarms;
  }
  if (!args.slip_out.empty()) {
    std::ofstream out(args.datasets.size() > 1 ? args.slip_out + "." + root.filename().string()
                                               : args.slip_out);
    out << "# t_start t_end wheel\n";
    for (const slam::SlipEvent& e : detector.events()) {
      out << e.t_start.to_string() << ' ' << e.t_end.to_string() << ' '
          << slam::io::to_string(e.wheel) << '\n';
    }
  }
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> double {
      if (i + 1 >= argc) {
        std::cerr << a << " needs a value\n";
        std::exit(2);
      }
      return std::atof(argv[++i]);
    };
    if (a == "--beta") args.base.beta_radps = value(), args.beta_set = true;
    else if (a == "--chi") args.base.chi_per_s = value(), args.chi_set = true;
    else if (a == "--window") args.base.window_s = value(), args.window_set = true;
    else if (a == "--agree") args.base.agree_ratio = value(), args.agree_set = true;
    else if (a == "--hold") args.base.recovery_hold_s = value(), args.hold_set = true;
    else if (a == "--max-latency") args.max_latency_s = value();
    else if (a == "--trace" && i + 1 < argc) args.trace = argv[++i];
    else if (a == "--slip-out" && i + 1 < argc) args.slip_out = argv[++i];
    else if (!a.empty() && a[0] == '-') {
      std::cerr << "unknown option " << a << "\n";
      return 2;
    } else {
      args.datasets.push_back(a);
    }
  }
  if (args.datasets.empty()) {
    std::cerr << "usage: slip_bench DATASET... [--beta B] [--chi C] [--window W] [--agree A] "
                 "[--hold H] [--max-latency S] [--trace FILE.csv] [--slip-out SLIP.txt]\n";
    return 2;
  }
  int truth = 0, in_time = 0, false_alarms = 0;
  double worst = 0.0;
  try {
    for (const std::string& d : args.datasets) {
      const Result r = run(d, args);
      truth += r.truth;
      in_time += r.detected_in_time;
      false_alarms += r.false_alarms;
      for (double l : r.latencies) worst = std::max(worst, l);
    }
  } catch (const std::exception& e) {
    std::cerr << "slip_bench: " << e.what() << "\n";
    return 2;
  }
  std::printf("total: %d/%d true slips detected within %.2f s (worst latency %.3f s), %d false alarms\n",
              in_time, truth, args.max_latency_s, worst, false_alarms);
  return in_time == truth && false_alarms == 0 ? 0 : 1;
}
