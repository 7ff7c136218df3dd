#pragma once
// The map file of loop closure (docs/loop.md, "Map file"): what LoopCloser::save_map writes and
// load_map reads. Internal to slam_loop.

#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <vector>

#include "api/calibration.hpp"
#include "api/time.hpp"
#include "slam/loop/pose_graph.hpp"
#include "slam/loop/vocabulary.hpp"
#include "slam/map/map.hpp"

namespace slam::loop::internal {

inline constexpr std::uint32_t kMapFormatVersion = 1;

struct MapNode {
  api::Time t;
  Eigen::Isometry3d T_world_body = Eigen::Isometry3d::Identity();  // corrected, levelled frame
  std::shared_ptr<const map::FrameFeatures> features;             // points + descriptors only
  BowVector bow;
};

struct MapContents {
  std::uint64_t vocabulary_fingerprint = 0;
  api::CameraIntrinsics camera;  // fx fy cx cy width height (distortion not stored)
  Eigen::Isometry3d T_body_camera = Eigen::Isometry3d::Identity();
  std::vector<MapNode> nodes;
  std::vector<PoseGraphEdge> edges;
};

// Throws std::runtime_error naming the file when it cannot be written.
void write_map_file(const std::filesystem::path& path, const MapContents& map);
// Throws std::runtime_error naming the file and the fault.
MapContents read_map_file(const std::filesystem::path& path);

}  // namespace slam::loop::internal
