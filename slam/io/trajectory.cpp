#include "slam/io/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "slam/io/text_table.hpp"

namespace slam::io {

std::vector<api::StampedPose> read_tum_trajectory(const std::filesystem::path& path,
                                                  TrajectoryReadReport* report) {
  TextTable table(path);
  std::vector<api::StampedPose> poses;
  TrajectoryReadReport r;
  while (table.next()) {
    table.expect_fields(8, 8);
    api::StampedPose pose;
    pose.t = table.seconds(0);
    pose.p = Eigen::Vector3d(table.number(1), table.number(2), table.number(3));
    pose.q_xyzw = Eigen::Vector4d(table.number(4), table.number(5), table.number(6), table.number(7));
    const double n = pose.q_xyzw.norm();
    if (std::abs(n - 1.0) > 1e-2) {
      table.fail("quaternion (qx qy qz qw) is not unit length (norm " + std::to_string(n) + ")");
    }
    pose.q_xyzw /= n;
    if (!poses.empty() && pose.t < poses.back().t) ++r.out_of_order;
    poses.push_back(pose);
  }
  if (poses.empty()) throw DatasetError(path.string() + ": no poses in file");
  // Stable sort then keep the last of each run of equal stamps, as a dict keyed by stamp would.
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

void write_tum_trajectory(const std::filesystem::path& path,
                          const std::vector<api::StampedPose>& poses) {
  const std::filesystem::path tmp = path.string() + ".tmp";
  {
    std::FILE* f = std::fopen(tmp.c_str(), "w");
    if (!f) throw DatasetError(path.string() + ": cannot write file");
    std::fprintf(f, "# timestamp tx ty tz qx qy qz qw\n");
    for (const auto& p : poses) {
      std::fprintf(f, "%s %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", p.t.to_string().c_str(), p.p.x(),
                   p.p.y(), p.p.z(), p.q_xyzw[0], p.q_xyzw[1], p.q_xyzw[2], p.q_xyzw[3]);
    }
    const bool ok = std::ferror(f) == 0;
    if (std::fclose(f) != 0 || !ok) {
      std::filesystem::remove(tmp);
      throw DatasetError(path.string() + ": write failed");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp);
    throw DatasetError(path.string() + ": cannot rename into place: " + ec.message());
  }
}

}  // namespace slam::io
