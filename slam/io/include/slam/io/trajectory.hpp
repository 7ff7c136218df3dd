#pragma once
/// @file
/// Trajectories: TUM format, one pose per line, "timestamp tx ty tz qx qy qz qw", the pose being
/// T_world_frame (for groundtruth.txt the camera's optical frame; see docs/dataset-format.md), and
/// the EuRoC/ASL ground-truth CSV.

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "api/samples.hpp"

namespace slam::io {

/// What reading a trajectory took in stride.
struct TrajectoryReadReport {
  std::size_t poses = 0;
  /// Lines whose stamp equalled an earlier line's. As the TUM tools (a Python dict) do, the later
  /// line wins.
  std::size_t repeated_stamps = 0;
  /// Lines whose stamp went back in time; the file is sorted by stamp on reading.
  std::size_t out_of_order = 0;
};

/// Reads a TUM trajectory, sorted by stamp, repeated stamps merged (last wins).
/// Throws DatasetError with file:line for a malformed line, a non-unit quaternion (|q| off by more
/// than 1e-2; nearly-unit ones are normalized) or an empty file.
std::vector<api::StampedPose> read_tum_trajectory(const std::filesystem::path& path,
                                                  TrajectoryReadReport* report = nullptr);

/// Reads EuRoC/ASL ground truth (mav0/state_groundtruth_estimate0/data.csv: "timestamp [ns],
/// p_RS_R xyz (m), q_RS wxyz, v_RS_R xyz, b_w xyz, b_a xyz"), keeping the pose T_world_body
/// (position and the w-first quaternion reordered to x y z w). Same rules as read_tum_trajectory.
std::vector<api::StampedPose> read_euroc_ground_truth(const std::filesystem::path& path,
                                                      TrajectoryReadReport* report = nullptr);

/// One TUM trajectory line without the newline: the stamp with 9 decimals, the pose with 9.
std::string format_tum_pose(const api::StampedPose& pose);

/// Writes a TUM trajectory, one format_tum_pose() line per pose after a "# timestamp ..." header.
/// Throws DatasetError when the file cannot be written. The file is written to a temporary name
/// and renamed into place.
void write_tum_trajectory(const std::filesystem::path& path,
                          const std::vector<api::StampedPose>& poses);

}  // namespace slam::io
