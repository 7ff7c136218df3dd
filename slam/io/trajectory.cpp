#include "slam/io/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "file_util.hpp"
#include "slam/io/text_table.hpp"

namespace slam::io {
namespace {

// Checks and normalizes a quaternion read from the current row of `table`.
Eigen::Vector4d unit_quaternion(const TextTable& table, const Eigen::Vector4d& q_xyzw) {
  const double n = q_xyzw.norm();
  if (std::abs(n - 1.0) > 1e-2) {
    table.fail("quaternion is not unit length (norm " + std::to_string(n) + ")");
  }
  return q_xyzw / n;
}

// Reads every row of `path` with `parse_row`, then sorts by stamp and merges repeated stamps,
// the later line winning as a dict keyed by stamp would.
template <class ParseRow>
std::vector<api::StampedPose> read_poses(const std::filesystem::path& path,
                                         TrajectoryReadReport* report, ParseRow parse_row) {
  TextTable table(path);
  std::vector<api::StampedPose> poses;
  TrajectoryReadReport r;
  while (table.next()) {
    const api::StampedPose pose = parse_row(table);
    if (!poses.empty() && pose.t < poses.back().t) ++r.out_of_order;
    poses.push_back(pose);
  }
  if (poses.empty()) throw DatasetError(path.string() + ": no poses in file");
  std::stable_sort(poses.begin(), poses.end(),
                   [](const api::StampedPose& a, const api::StampedPose& b) { return a.t < b.t; });
  std::vector<api::StampedPose> unique;
  unique.reserve(poses.size());
  for (const auto& p : poses) {
    if (!unique.empty() && unique.back().t == p.t) {
      unique.back() = p;
      ++r.repeated_stamps;
    } else {
      unique.push_back(p);
    }
  }
  r.poses = unique.size();
  if (report) *report = r;
  return unique;
}

}  // namespace

std::vector<api::StampedPose> read_tum_trajectory(const std::filesystem::path& path,
                                                  TrajectoryReadReport* report) {
  return read_poses(path, report, [](const TextTable& table) {
    table.expect_fields(8, 8);
    api::StampedPose pose;
    pose.t = table.seconds(0);
    pose.p = Eigen::Vector3d(table.number(1), table.number(2), table.number(3));
    pose.q_xyzw = unit_quaternion(
        table, Eigen::Vector4d(table.number(4), table.number(5), table.number(6), table.number(7)));
    return pose;
  });
}

std::vector<api::StampedPose> read_euroc_ground_truth(const std::filesystem::path& path,
                                                      TrajectoryReadReport* report) {
  return read_poses(path, report, [](const TextTable& table) {
    // 17 columns in the ASL files; only stamp, position and orientation are used.
    table.expect_fields(8, 17);
    api::StampedPose pose;
    pose.t = table.nanoseconds(0);
    pose.p = Eigen::Vector3d(table.number(1), table.number(2), table.number(3));
    pose.q_xyzw = unit_quaternion(
        table, Eigen::Vector4d(table.number(5), table.number(6), table.number(7), table.number(4)));
    return pose;
  });
}

std::string format_tum_pose(const api::StampedPose& p) {
  if (!p.p.allFinite() || !p.q_xyzw.allFinite()) {
    throw DatasetError("cannot write a non-finite pose (t = " + p.t.to_string() + " s)");
  }
  char buf[512];
  const int n = std::snprintf(buf, sizeof buf, "%s %.9f %.9f %.9f %.9f %.9f %.9f %.9f",
                              p.t.to_string().c_str(), p.p.x(), p.p.y(), p.p.z(), p.q_xyzw[0],
                              p.q_xyzw[1], p.q_xyzw[2], p.q_xyzw[3]);
  if (n < 0 || n >= static_cast<int>(sizeof buf)) {
    throw DatasetError("pose at t = " + p.t.to_string() + " s is too large to write");
  }
  return buf;
}

void write_tum_trajectory(const std::filesystem::path& path,
                          const std::vector<api::StampedPose>& poses) {
  std::string content = "# timestamp tx ty tz qx qy qz qw\n";
  for (const auto& p : poses) {
    content += format_tum_pose(p);
    content += '\n';
  }
  detail::write_text_file(path, content);
}

}  // namespace slam::io
