// The map file (docs/loop.md, "Map file"), little-endian, version 1:
//   magic "RBTLPMAP" (8 bytes), u32 version, u64 vocabulary fingerprint,
//   f64 fx fy cx cy, u32 width height, 12 f64 T_body_camera (3 x 4, row-major),
//   u32 node count N, u32 edge count E,
//   N nodes: i64 stamp (ns), 12 f64 T_world_body, u32 point count P,
//            P points: f32 u v (undistorted px), f32 depth (m, 0 none), u8 octave, f32 scale,
//                      32-byte ORB descriptor,
//            u32 word count B, B words: u32 word id, f32 weight,
//   E edges: u32 from, u32 to, u8 kind (0 sequential, 1 loop), 12 f64 T_from_to,
//   u64 FNV-1a hash of every byte before it.
// read_map_file() bounds-checks every field before it allocates or reads, so a truncated or
// corrupt file is an error naming the fault, never a crash.

#include "map_file.hpp"

#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <system_error>

namespace slam::loop::internal {

namespace {

constexpr char kMagic[8] = {'R', 'B', 'T', 'L', 'P', 'M', 'A', 'P'};
constexpr std::size_t kPointBytes = 4 * 3 + 1 + 4 + 32;
constexpr std::size_t kWordBytes = 8;
constexpr std::size_t kPoseBytes = 12 * 8;
constexpr std::size_t kEdgeBytes = 4 + 4 + 1 + kPoseBytes;

std::uint64_t fnv1a(const std::uint8_t* data, std::size_t n) {
  std::uint64_t h = 14695981039346656037ull;
  for (std::size_t i = 0; i < n; ++i) h = (h ^ data[i]) * 1099511628211ull;
  return h;
}

class Writer {
 public:
  template <typename T>
  void put(T v) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(&v);  // little-endian hosts only (x86, arm)
    bytes.insert(bytes.end(), p, p + sizeof(T));
  }
  void put_pose(const Eigen::Isometry3d& T) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) put<double>(T.matrix()(r, c));
    }
  }
  std::vector<std::uint8_t> bytes;
};

class Reader {
 public:
  Reader(const std::filesystem::path& path, const std::uint8_t* data, std::size_t size)
      : path_(path), data_(data), size_(size) {}
  [[noreturn]] void fail(const std::string& what) const {
    throw std::runtime_error("map file " + path_.string() + ": " + what);
  }
  void need(std::size_t n) const {
    if (n > size_ - at_) {
      fail("truncated (" + std::to_string(size_ + 8) + " bytes; field at byte " + std::to_string(at_) + " needs " +
           std::to_string(n) + " more)");
    }
  }
  template <typename T>
  T get() {
    need(sizeof(T));
    T v;
    std::memcpy(&v, data_ + at_, sizeof(T));
    at_ += sizeof(T);
    return v;
  }
  Eigen::Isometry3d get_pose(const char* what) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) T.matrix()(r, c) = get<double>();
    }
    const Eigen::Matrix3d R = T.linear();
    if (!T.matrix().allFinite() || (R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
        R.determinant() < 0) {
      fail(std::string("corrupt ") + what + " (not a rigid transform)");
    }
    return T;
  }
  // A count of items of `bytes_each` that must fit in what is left.
  std::uint32_t get_count(std::size_t bytes_each, const char* what) {
    const auto n = get<std::uint32_t>();
    if (std::uint64_t{n} * bytes_each > size_ - at_) {
      fail(std::string("truncated or corrupt (") + std::to_string(n) + " " + what + " announced, " +
           std::to_string(size_ - at_) + " bytes left)");
    }
    return n;
  }
  std::size_t at() const { return at_; }

 private:
  const std::filesystem::path& path_;
  const std::uint8_t* data_;
  std::size_t size_;  // without the checksum
  std::size_t at_ = 0;
};

}  // namespace

void write_map_file(const std::filesystem::path& path, const MapContents& map) {
  Writer w;
  w.bytes.assign(std::begin(kMagic), std::end(kMagic));
  w.put<std::uint32_t>(kMapFormatVersion);
  w.put<std::uint64_t>(map.vocabulary_fingerprint);
  for (double v : {map.camera.fx, map.camera.fy, map.camera.cx, map.camera.cy}) w.put<double>(v);
  w.put<std::uint32_t>(static_cast<std::uint32_t>(map.camera.width));
  w.put<std::uint32_t>(static_cast<std::uint32_t>(map.camera.height));
  w.put_pose(map.T_body_camera);
  w.put<std::uint32_t>(static_cast<std::uint32_t>(map.nodes.size()));
  w.put<std::uint32_t>(static_cast<std::uint32_t>(map.edges.size()));
  for (const MapNode& n : map.nodes) {
    w.put<std::int64_t>(n.t.ns());
    w.put_pose(n.T_world_body);
    const std::size_t points = n.features ? std::min(n.features->points.size(), n.features->point_descriptors.size()) : 0;
    w.put<std::uint32_t>(static_cast<std::uint32_t>(points));
    for (std::size_t i = 0; i < points; ++i) {
      const map::KeyPointObs& p = n.features->points[i];
      w.put<float>(static_cast<float>(p.uv_px.x()));
      w.put<float>(static_cast<float>(p.uv_px.y()));
      w.put<float>(static_cast<float>(p.depth_m));
      w.put<std::uint8_t>(static_cast<std::uint8_t>(p.octave));
      w.put<float>(static_cast<float>(p.scale));
      const map::Descriptor& d = n.features->point_descriptors[i];
      w.bytes.insert(w.bytes.end(), d.begin(), d.end());
    }
    w.put<std::uint32_t>(static_cast<std::uint32_t>(n.bow.size()));
    for (const auto& [word, weight] : n.bow) {
      w.put<std::uint32_t>(word);
      w.put<float>(weight);
    }
  }
  for (const PoseGraphEdge& e : map.edges) {
    w.put<std::uint32_t>(static_cast<std::uint32_t>(e.from));
    w.put<std::uint32_t>(static_cast<std::uint32_t>(e.to));
    w.put<std::uint8_t>(e.kind == EdgeKind::kLoop ? 1 : 0);
    w.put_pose(e.T_from_to);
  }
  w.put<std::uint64_t>(fnv1a(w.bytes.data(), w.bytes.size()));

  std::filesystem::path tmp = path;
  tmp += ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error("map file " + path.string() + ": cannot open " + tmp.string() + " for writing");
    out.write(reinterpret_cast<const char*>(w.bytes.data()), static_cast<std::streamsize>(w.bytes.size()));
    out.close();
    if (!out) throw std::runtime_error("map file " + path.string() + ": write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw std::runtime_error("map file " + path.string() + ": cannot rename " + tmp.string() + ": " + ec.message());
}

MapContents read_map_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("map file " + path.string() + ": cannot be opened");
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw std::runtime_error("map file " + path.string() + ": read error");
  if (bytes.size() < sizeof(kMagic) || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    throw std::runtime_error("map file " + path.string() + ": not a robotd map file (no RBTLPMAP magic)");
  }
  if (bytes.size() < sizeof(kMagic) + 4 + 8) {
    throw std::runtime_error("map file " + path.string() + ": truncated header (" + std::to_string(bytes.size()) +
                             " bytes)");
  }
  Reader r(path, bytes.data(), bytes.size() - 8);
  r.get<std::uint64_t>();  // the magic, checked above
  const auto version = r.get<std::uint32_t>();
  if (version != kMapFormatVersion) {
    r.fail("format version " + std::to_string(version) + ", this build reads version " +
           std::to_string(kMapFormatVersion));
  }
  MapContents map;
  map.vocabulary_fingerprint = r.get<std::uint64_t>();
  map.camera.fx = r.get<double>();
  map.camera.fy = r.get<double>();
  map.camera.cx = r.get<double>();
  map.camera.cy = r.get<double>();
  map.camera.width = static_cast<int>(r.get<std::uint32_t>());
  map.camera.height = static_cast<int>(r.get<std::uint32_t>());
  if (!(map.camera.fx > 0 && map.camera.fy > 0) || map.camera.width <= 0 || map.camera.height <= 0 ||
      map.camera.width > 100000 || map.camera.height > 100000) {
    r.fail("corrupt header (camera intrinsics)");
  }
  map.T_body_camera = r.get_pose("T_body_camera");
  const std::uint32_t nodes = r.get<std::uint32_t>();
  const std::uint32_t edges = r.get<std::uint32_t>();
  // Each node takes at least its stamp, pose and two counts.
  if (std::uint64_t{nodes} * (8 + kPoseBytes + 8) + std::uint64_t{edges} * kEdgeBytes > bytes.size()) {
    r.fail("truncated or corrupt (" + std::to_string(nodes) + " keyframes and " + std::to_string(edges) +
           " edges announced in " + std::to_string(bytes.size()) + " bytes)");
  }
  map.nodes.reserve(nodes);
  for (std::uint32_t k = 0; k < nodes; ++k) {
    MapNode n;
    n.t = api::Time::from_ns(r.get<std::int64_t>());
    if (k > 0 && n.t <= map.nodes.back().t) r.fail("corrupt (keyframe " + std::to_string(k) + ": stamps not increasing)");
    n.T_world_body = r.get_pose("keyframe pose");
    auto features = std::make_shared<map::FrameFeatures>();
    const std::uint32_t points = r.get_count(kPointBytes, "points");
    features->points.resize(points);
    features->point_descriptors.resize(points);
    for (std::uint32_t i = 0; i < points; ++i) {
      map::KeyPointObs& p = features->points[i];
      const float u = r.get<float>(), v = r.get<float>(), z = r.get<float>();
      p.octave = r.get<std::uint8_t>();
      const float scale = r.get<float>();
      if (!std::isfinite(u) || !std::isfinite(v) || !std::isfinite(z) || z < 0 || !(scale >= 1.0f) || !std::isfinite(scale)) {
        r.fail("corrupt (keyframe " + std::to_string(k) + ", point " + std::to_string(i) + ")");
      }
      p.uv_px = Eigen::Vector2d(u, v);
      p.depth_m = z;
      p.scale = scale;
      for (auto& b : features->point_descriptors[i]) b = r.get<std::uint8_t>();
    }
    n.features = std::move(features);
    const std::uint32_t words = r.get_count(kWordBytes, "words");
    n.bow.reserve(words);
    for (std::uint32_t i = 0; i < words; ++i) {
      const auto word = r.get<std::uint32_t>();
      const auto weight = r.get<float>();
      if (!std::isfinite(weight) || weight < 0 || (i > 0 && word <= n.bow.back().first)) {
        r.fail("corrupt (keyframe " + std::to_string(k) + ": bag of words)");
      }
      n.bow.emplace_back(word, weight);
    }
    map.nodes.push_back(std::move(n));
  }
  map.edges.reserve(edges);
  for (std::uint32_t k = 0; k < edges; ++k) {
    PoseGraphEdge e;
    e.from = r.get<std::uint32_t>();
    e.to = r.get<std::uint32_t>();
    const auto kind = r.get<std::uint8_t>();
    if (e.from >= nodes || e.to >= nodes || e.from == e.to || kind > 1) {
      r.fail("corrupt (edge " + std::to_string(k) + ")");
    }
    e.kind = kind == 1 ? EdgeKind::kLoop : EdgeKind::kSequential;
    e.T_from_to = r.get_pose("edge");
    map.edges.push_back(e);
  }
  if (r.at() != bytes.size() - 8) {
    r.fail("corrupt (" + std::to_string(bytes.size() - 8 - r.at()) + " bytes after the last edge)");
  }
  std::uint64_t stored;
  std::memcpy(&stored, bytes.data() + bytes.size() - 8, 8);
  if (fnv1a(bytes.data(), bytes.size() - 8) != stored) r.fail("corrupt (checksum mismatch)");
  return map;
}

}  // namespace slam::loop::internal
