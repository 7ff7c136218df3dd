#include "sim/recorder.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "sim/path.hpp"
#include "sim/render/rng.hpp"
#include "sim/render/preview.hpp"
#include "slam/io/dataset_writer.hpp"

namespace sim {
namespace {

slam::geometry::SE3 to_se3(const Eigen::Isometry3d& T) {
  return slam::geometry::SE3(slam::geometry::SO3::from_matrix(T.linear()), T.translation());
}

api::StampedPose to_stamped(api::Time t, const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.linear());
  api::StampedPose p;
  p.t = t;
  p.p = T.translation();
  p.q_xyzw = Eigen::Vector4d(q.x(), q.y(), q.z(), q.w());
  return p;
}

// Throws std::invalid_argument when the scenario's path asks more than the robot can do.
void require_feasible(const Scenario& scenario) {
  const FeasibilityReport f = check_feasibility(ReferencePath(scenario.path), scenario.world_options.robot);
  if (!f.feasible) throw std::invalid_argument("scenario '" + scenario.name + "': " + f.summary());
}

struct DriveResult {
  double max_tracking_error_m = 0.0;
  std::vector<api::SlipInterval> slips;  // ground truth, forced and traction slips
};

// Runs the scenario's world under the path follower up to until_s, calling `callbacks`.
// The caller has checked the path with require_feasible().
DriveResult drive(const Scenario& scenario, WorldCallbacks callbacks, double until_s,
                  const std::function<void(double)>& progress) {
  const ReferencePath path(scenario.path);
  const DiffDriveOptions& robot = scenario.world_options.robot;
  const PathFollower follower(path, robot);
  const PlanarPose& start = scenario.path.front();
  World world(scenario.world_options, start.x_m, start.y_m, start.yaw_rad);
  world.set_callbacks(std::move(callbacks));
  double worst = 0.0;
  world.set_controller([&](double t, const BodyState& body) {
    const PathReference ref = path.at(t);
    worst = std::max(worst, std::hypot(ref.x_m - body.x_m, ref.y_m - body.y_m));
    return follower.command(t, body);
  });
  for (double t = 0.0; t < until_s;) {
    t = std::min(until_s, t + 1.0);
    world.advance_to(t);
    if (progress) progress(t / until_s);
  }
  return {worst, world.slip_intervals()};
}

}  // namespace

api::CameraIntrinsics default_camera_intrinsics() {
  return api::CameraIntrinsics{640, 480, 615.0, 615.0, 319.5, 239.5, {}};
}

RecordOptions::RecordOptions() { render.intrinsics = default_camera_intrinsics(); }

RecordReport record_scenario(const Scenario& scenario, const std::filesystem::path& out,
                             const RecordOptions& options) {
  require_feasible(scenario);
  // A throwaway world only to read the calibration this scenario's sensors have.
  const api::Calibration calibration =
      World(scenario.world_options, 0, 0, 0).calibration(options.render.intrinsics);
  slam::io::DatasetWriterOptions wo;
  wo.overwrite = options.overwrite;
  slam::io::DatasetWriter writer(out, calibration, wo);
  render::Renderer renderer(options.render);
  RecordReport report;
  const double camera_offset = scenario.world_options.camera_time_offset_s;

  WorldCallbacks cb;
  cb.on_imu = [&](const api::ImuSample& s) {
    writer.add(s);
    ++report.imu_samples;
  };
  cb.on_wheels = [&](const api::WheelSample& s) {
    writer.add(s);
    ++report.wheel_samples;
  };
  cb.on_ground_truth = [&](api::Time t, const Eigen::Isometry3d& T_world_body) {
    writer.add_ground_truth(to_stamped(t, T_world_body));
    ++report.ground_truth_poses;
  };
  if (options.images) {
    cb.on_camera = [&](api::Time t, const Eigen::Isometry3d& T_world_camera) {
      const api::Time t_true = t + (-camera_offset);
      render::RenderedFrame f = renderer.render(scenario.world->scene, t_true, to_se3(T_world_camera),
                                                render::frame_seed(scenario.world_options.seed, report.frames));
      writer.add(api::ImageFrame{t, std::move(f.color), std::move(f.depth)});
      ++report.frames;
    };
  }
  const DriveResult result = drive(scenario, std::move(cb), scenario.duration_s, options.progress);
  // Slip intervals are known once the run is over (traction slips are detected on the way).
  for (const auto& slip : result.slips) writer.add(slip);
  report.slip_intervals = result.slips.size();
  report.max_tracking_error_m = result.max_tracking_error_m;
  report.sim_duration_s = scenario.duration_s;
  writer.finish();
  return report;
}

}  // namespace sim

namespace sim {
namespace {

cv::Mat to_mat(const api::Image& image) {
  const int type = image.format == api::PixelFormat::kDepthU16 ? CV_16UC1 : CV_8UC3;
  return cv::Mat(image.height, image.width, type, const_cast<std::uint8_t*>(image.data->data()),
                 image.step).clone();
}

}  // namespace

void write_contact_sheet(const Scenario& scenario, const std::filesystem::path& png,
                         double frame_time_s) {
  require_feasible(scenario);
  if (frame_time_s < 0.0) frame_time_s = scenario.preview_time_s;
  if (frame_time_s < 0.0) frame_time_s = 0.5 * scenario.duration_s;
  // Ground truth of the whole run, and the camera pose at the chosen instant.
  std::vector<Eigen::Vector2d> path;
  Eigen::Isometry3d T_world_camera = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_world_body = Eigen::Isometry3d::Identity();
  api::Time frame_stamp;
  bool have_frame = false;
  WorldCallbacks cb;
  cb.on_ground_truth = [&](api::Time, const Eigen::Isometry3d& T) {
    path.emplace_back(T.translation().x(), T.translation().y());
  };
  const api::Time t_frame = scenario.world_options.start_time + frame_time_s;
  cb.on_camera = [&](api::Time t, const Eigen::Isometry3d& T) {
    if (!have_frame && t >= t_frame) {
      have_frame = true;
      frame_stamp = t;
      T_world_camera = T;
      T_world_body = T * scenario.world_options.camera.T_body_camera().inverse();
    }
  };
  drive(scenario, std::move(cb), scenario.duration_s, nullptr);

  RecordOptions ro;
  render::Renderer renderer(ro.render);
  const render::RenderedFrame frame =
      renderer.render(scenario.world->scene, frame_stamp, to_se3(T_world_camera), 1);
  cv::Mat rgb;
  cv::cvtColor(to_mat(frame.color), rgb, cv::COLOR_RGB2BGR);
  const cv::Mat depth16 = to_mat(frame.depth);
  cv::Mat depth8;
  depth16.convertTo(depth8, CV_8U, 255.0 / (8.0 * ro.render.depth_scale));
  cv::Mat depth;
  cv::applyColorMap(depth8, depth, cv::COLORMAP_TURBO);
  depth.setTo(cv::Scalar(0, 0, 0), depth16 == 0);

  // Top-down map around the path, 480 px high.
  Eigen::AlignedBox2d box;
  for (const auto& p : path) box.extend(p);
  // At most 4:3 wide, so a straight road does not make a strip.
  const double min_h = box.sizes().x() * 0.75;
  if (box.sizes().y() < min_h) {
    const double pad = 0.5 * (min_h - box.sizes().y());
    box.extend(Eigen::Vector2d(box.min().x(), box.min().y() - pad));
    box.extend(Eigen::Vector2d(box.max().x(), box.max().y() + pad));
  }
  const double margin = std::max(2.0, 0.15 * box.sizes().maxCoeff());
  const double px_per_m = std::min(480.0 / (box.sizes().y() + 2 * margin), 640.0 / (box.sizes().x() + 2 * margin));
  const render::MapView view = render::MapView::fit(box, px_per_m, margin);
  cv::Mat map_rgb = to_mat(render::top_down_map(scenario.world->scene, frame_stamp, view));
  cv::Mat map;
  cv::cvtColor(map_rgb, map, cv::COLOR_RGB2BGR);
  std::vector<cv::Point> poly;
  for (const auto& p : path) {
    const Eigen::Vector2d px = view.to_pixel(p);
    poly.emplace_back(static_cast<int>(std::lround(px.x())), static_cast<int>(std::lround(px.y())));
  }
  cv::polylines(map, poly, false, cv::Scalar(40, 170, 40), 2, cv::LINE_AA);
  if (!poly.empty()) cv::circle(map, poly.front(), 6, cv::Scalar(200, 120, 0), 2, cv::LINE_AA);
  const Eigen::Vector2d robot = view.to_pixel(T_world_body.translation().head<2>());
  const Eigen::Vector2d ahead = view.to_pixel((T_world_body * Eigen::Vector3d(1.0, 0, 0)).head<2>());
  cv::arrowedLine(map, cv::Point2d(robot.x(), robot.y()), cv::Point2d(ahead.x(), ahead.y()),
                  cv::Scalar(0, 0, 230), 2, cv::LINE_AA, 0, 0.3);
  cv::Mat map480;
  const double scale = 480.0 / map.rows;
  cv::resize(map, map480, cv::Size(static_cast<int>(map.cols * scale), 480), 0, 0, cv::INTER_AREA);

  const int title_h = 40;
  cv::Mat sheet(480 + title_h, rgb.cols + depth.cols + map480.cols, CV_8UC3, cv::Scalar(255, 255, 255));
  rgb.copyTo(sheet(cv::Rect(0, title_h, rgb.cols, 480)));
  depth.copyTo(sheet(cv::Rect(rgb.cols, title_h, depth.cols, 480)));
  map480.copyTo(sheet(cv::Rect(rgb.cols + depth.cols, title_h, map480.cols, 480)));
  char title[256];
  std::snprintf(title, sizeof title, "%s  -  %s  (frame at t = %.1f s; depth 0-8 m)",
                scenario.name.c_str(), scenario.description.c_str(), frame_time_s);
  cv::putText(sheet, title, cv::Point(10, 27), cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(20, 20, 20), 1,
              cv::LINE_AA);
  if (!cv::imwrite(png.string(), sheet)) {
    throw std::runtime_error(png.string() + ": cannot write the contact sheet");
  }
}

std::filesystem::path record_once(std::string_view scenario, double seconds, const std::filesystem::path& dir) {
  if (std::filesystem::exists(dir / "rgb.txt")) return dir;
  Scenario s = make_scenario(scenario, {});
  s.duration_s = seconds;
  return record_once(s, dir);
}

std::filesystem::path record_once(const Scenario& scenario, const std::filesystem::path& dir) {
  namespace fs = std::filesystem;
  if (fs::exists(dir / "rgb.txt")) return dir;
  // Test processes run in parallel (ctest -j) and may want the same recording at once: each
  // records into a folder of its own and renames it into place; a rename onto a folder another
  // process finished first fails, and that one is used.
  const fs::path mine = dir.string() + ".pid" + std::to_string(::getpid());
  RecordOptions ro;
  ro.overwrite = true;
  record_scenario(scenario, mine, ro);
  std::error_code ec;
  if (fs::exists(dir) && !fs::exists(dir / "rgb.txt")) fs::remove_all(dir, ec);  // a broken leftover
  fs::rename(mine, dir, ec);
  if (ec) {
    fs::remove_all(mine, ec);
    if (!fs::exists(dir / "rgb.txt")) throw std::runtime_error("record_once: cannot put the recording at " + dir.string());
  }
  return dir;
}

}  // namespace sim
