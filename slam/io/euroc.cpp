#include "slam/io/euroc.hpp"

#include <Eigen/SVD>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "slam/io/text_table.hpp"

namespace slam::io {
namespace {

// A sensor.yaml opened with OpenCV's FileStorage, with errors naming the file and key.
class SensorYaml {
 public:
  explicit SensorYaml(std::filesystem::path path) : path_(std::move(path)) {
    if (!std::filesystem::is_regular_file(path_)) fail("cannot open file");
    try {
      fs_.open(path_.string(), cv::FileStorage::READ);
    } catch (const cv::Exception& e) {
      fail(std::string("not a readable YAML file: ") + e.what());
    }
    if (!fs_.isOpened()) fail("not a readable YAML file (it must start with %YAML:1.0)");
  }

  bool has(const char* key) const { return !fs_[key].empty(); }

  // A list of min_count to max_count numbers.
  std::vector<double> numbers(const cv::FileNode& node, const std::string& key,
                              std::size_t min_count, std::size_t max_count) const {
    if (node.empty()) fail("missing key '" + key + "'");
    if (!node.isSeq() || node.size() < min_count || node.size() > max_count) {
      fail("'" + key + "' must be a list of " + std::to_string(min_count) +
           (max_count == min_count ? "" : " to " + std::to_string(max_count)) + " numbers");
    }
    std::vector<double> out;
    for (const auto& e : node) {
      if (!e.isReal() && !e.isInt()) fail("'" + key + "' must be a list of numbers");
      out.push_back(static_cast<double>(e));
    }
    return out;
  }
  std::vector<double> numbers(const char* key, std::size_t min_count, std::size_t max_count) const {
    return numbers(fs_[key], key, min_count, max_count);
  }

  double number(const char* key, double fallback) const {
    const cv::FileNode node = fs_[key];
    if (node.empty()) return fallback;
    if (!node.isReal() && !node.isInt()) fail(std::string("'") + key + "' must be a number");
    return static_cast<double>(node);
  }

  std::string text(const char* key) const {
    const cv::FileNode node = fs_[key];
    return node.isString() ? static_cast<std::string>(node) : std::string();
  }

  /// T_BS: {rows: 4, cols: 4, data: [16 numbers, row-major]}.
  Eigen::Isometry3d pose(const char* key) const {
    const std::vector<double> d = numbers(fs_[key]["data"], std::string(key) + ".data", 16, 16);
    Eigen::Matrix4d M;
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) M(r, c) = d[4 * r + c];
    }
    const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
    if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-4 || R.determinant() < 0 ||
        (M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-9) {
      fail(std::string("'") + key + "' is not a rigid transform");
    }
    // The files print 12 digits: project onto the nearest rotation.
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = svd.matrixU() * svd.matrixV().transpose();
    T.translation() = M.topRightCorner<3, 1>();
    return T;
  }

  [[noreturn]] void fail(const std::string& message) const {
    throw DatasetError(path_.string() + ": " + message);
  }

 private:
  std::filesystem::path path_;
  cv::FileStorage fs_;
};

}  // namespace

EurocCamera read_euroc_camera_yaml(const std::filesystem::path& path) {
  const SensorYaml yaml(path);
  EurocCamera cam;
  const std::string model = yaml.text("camera_model");
  if (model != "pinhole") yaml.fail("camera_model must be 'pinhole', found '" + model + "'");
  const auto k = yaml.numbers("intrinsics", 4, 4);
  const auto res = yaml.numbers("resolution", 2, 2);
  cam.intrinsics.fx = k[0];
  cam.intrinsics.fy = k[1];
  cam.intrinsics.cx = k[2];
  cam.intrinsics.cy = k[3];
  cam.intrinsics.width = static_cast<int>(res[0]);
  cam.intrinsics.height = static_cast<int>(res[1]);
  if (!(k[0] > 0 && k[1] > 0) || cam.intrinsics.width <= 0 || cam.intrinsics.height <= 0 ||
      cam.intrinsics.width != res[0] || cam.intrinsics.height != res[1]) {
    yaml.fail("intrinsics must have positive focal lengths and resolution positive integers");
  }
  if (yaml.has("distortion_coefficients")) {
    const std::string dmodel = yaml.text("distortion_model");
    if (dmodel != "radial-tangential" && dmodel != "radtan" && dmodel != "plumb_bob") {
      yaml.fail("distortion_model must be radial-tangential, found '" + dmodel + "'");
    }
    // k1 k2 p1 p2 in EuRoC; a fifth (k3) is taken too.
    cam.intrinsics.distortion = yaml.numbers("distortion_coefficients", 4, 5);
  }
  cam.T_body_camera = yaml.pose("T_BS");
  cam.rate_hz = yaml.number("rate_hz", 0.0);
  return cam;
}

EurocImu read_euroc_imu_yaml(const std::filesystem::path& path) {
  const SensorYaml yaml(path);
  EurocImu imu;
  imu.T_body_imu = yaml.pose("T_BS");
  imu.rate_hz = yaml.number("rate_hz", 0.0);
  api::ImuNoise& n = imu.noise;
  n.gyro_noise_density = yaml.number("gyroscope_noise_density", n.gyro_noise_density);
  n.gyro_random_walk = yaml.number("gyroscope_random_walk", n.gyro_random_walk);
  n.accel_noise_density = yaml.number("accelerometer_noise_density", n.accel_noise_density);
  n.accel_random_walk = yaml.number("accelerometer_random_walk", n.accel_random_walk);
  for (double v :
       {n.gyro_noise_density, n.gyro_random_walk, n.accel_noise_density, n.accel_random_walk}) {
    if (!(v > 0.0)) yaml.fail("noise figures must be > 0");
  }
  return imu;
}

api::Calibration read_euroc_calibration(const std::filesystem::path& mav0) {
  const EurocCamera cam = read_euroc_camera_yaml(mav0 / "cam0" / "sensor.yaml");
  api::Calibration c;
  c.camera = cam.intrinsics;
  c.T_body_camera = cam.T_body_camera;
  const std::filesystem::path imu_yaml = mav0 / "imu0" / "sensor.yaml";
  if (std::filesystem::exists(imu_yaml)) {
    const EurocImu imu = read_euroc_imu_yaml(imu_yaml);
    c.T_body_imu = imu.T_body_imu;
    c.imu = imu.noise;
  }
  return c;
}

}  // namespace slam::io
