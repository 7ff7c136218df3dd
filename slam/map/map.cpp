#include "slam/map/map.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace slam::map {

Descriptor representative(const std::vector<Descriptor>& descriptors) {
  if (descriptors.empty()) return {};
  const std::size_t n = descriptors.size();
  if (n <= 2) return descriptors.front();
  std::vector<int> row(n);
  int best_median = 1 << 30;
  std::size_t best = 0;
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < n; ++j) row[j] = hamming(descriptors[i], descriptors[j]);
    std::nth_element(row.begin(), row.begin() + static_cast<std::ptrdiff_t>((n - 1) / 2), row.end());
    const int median = row[(n - 1) / 2];
    if (median < best_median) {
      best_median = median;
      best = i;
    }
  }
  return descriptors[best];
}

namespace {

template <typename Container>
auto* find_in(Container& c, Id id) {
  auto it = c.find(id);
  return it == c.end() ? nullptr : &it->second;
}

void set_slot(std::vector<Id>& ids, int index, Id value) {
  if (index < 0) throw std::out_of_range("map: negative feature index");
  if (static_cast<std::size_t>(index) >= ids.size()) ids.resize(static_cast<std::size_t>(index) + 1, kNoId);
  ids[static_cast<std::size_t>(index)] = value;
}

}  // namespace

KeyFrame* MapData::keyframe(Id id) { return find_in(keyframes_, id); }
MapPoint* MapData::point(Id id) { return find_in(points_, id); }
MapLine* MapData::line(Id id) { return find_in(lines_, id); }
MapPlane* MapData::plane(Id id) { return find_in(planes_, id); }
const KeyFrame* MapData::keyframe(Id id) const { return find_in(keyframes_, id); }
const MapPoint* MapData::point(Id id) const { return find_in(points_, id); }
const MapLine* MapData::line(Id id) const { return find_in(lines_, id); }
const MapPlane* MapData::plane(Id id) const { return find_in(planes_, id); }

Id MapData::add_keyframe(KeyFrame kf) {
  kf.id = next_id_++;
  kf.seq = next_seq_++;
  kf.covisibility.clear();
  const Id id = kf.id;
  auto pending_points = std::move(kf.point_ids);
  auto pending_lines = std::move(kf.line_ids);
  auto pending_planes = std::move(kf.plane_ids);
  if (kf.features) {
    kf.point_ids.assign(kf.features->points.size(), kNoId);
    kf.line_ids.assign(kf.features->lines.size(), kNoId);
    kf.plane_ids.assign(kf.features->planes.size(), kNoId);
  }
  keyframes_.emplace(id, std::move(kf));
  for (std::size_t i = 0; i < pending_points.size(); ++i) {
    if (pending_points[i] != kNoId && points_.count(pending_points[i])) {
      add_point_observation(id, pending_points[i], static_cast<int>(i));
    }
  }
  for (std::size_t i = 0; i < pending_lines.size(); ++i) {
    if (pending_lines[i] != kNoId && lines_.count(pending_lines[i])) {
      add_line_observation(id, pending_lines[i], static_cast<int>(i));
    }
  }
  for (std::size_t i = 0; i < pending_planes.size(); ++i) {
    if (pending_planes[i] != kNoId && planes_.count(pending_planes[i])) {
      add_plane_observation(id, pending_planes[i], static_cast<int>(i));
    }
  }
  return id;
}

Id MapData::add_point(MapPoint p) {
  p.id = next_id_++;
  p.observations.clear();
  const Id id = p.id;
  points_.emplace(id, std::move(p));
  return id;
}
Id MapData::add_line(MapLine l) {
  l.id = next_id_++;
  l.observations.clear();
  const Id id = l.id;
  lines_.emplace(id, std::move(l));
  return id;
}
Id MapData::add_plane(MapPlane p) {
  p.id = next_id_++;
  p.observations.clear();
  const Id id = p.id;
  planes_.emplace(id, std::move(p));
  return id;
}

void MapData::add_point_observation(Id kf_id, Id point_id, int index) {
  KeyFrame* kf = keyframe(kf_id);
  MapPoint* p = point(point_id);
  if (!kf || !p) throw std::out_of_range("map: add_point_observation of an unknown keyframe or point");
  if (p->observations.count(kf_id)) return;  // one observation per keyframe
  const auto slot = static_cast<std::size_t>(index);
  if (slot < kf->point_ids.size() && kf->point_ids[slot] != kNoId && kf->point_ids[slot] != point_id) {
    erase_point_observation(kf_id, kf->point_ids[slot]);
    p = point(point_id);
  }
  set_slot(kf->point_ids, index, point_id);
  p->observations[kf_id] = index;
  if (p->first_keyframe == kNoId) p->first_keyframe = kf_id;
  if (p->reference_keyframe == kNoId) p->reference_keyframe = kf_id;
  if (p->created_seq < 0) p->created_seq = kf->seq;
}

void MapData::add_line_observation(Id kf_id, Id line_id, int index) {
  KeyFrame* kf = keyframe(kf_id);
  MapLine* l = line(line_id);
  if (!kf || !l) throw std::out_of_range("map: add_line_observation of an unknown keyframe or line");
  if (l->observations.count(kf_id)) return;
  const auto slot = static_cast<std::size_t>(index);
  if (slot < kf->line_ids.size() && kf->line_ids[slot] != kNoId && kf->line_ids[slot] != line_id) {
    erase_line_observation(kf_id, kf->line_ids[slot]);
    l = line(line_id);
  }
  set_slot(kf->line_ids, index, line_id);
  l->observations[kf_id] = index;
  if (l->first_keyframe == kNoId) l->first_keyframe = kf_id;
  if (l->created_seq < 0) l->created_seq = kf->seq;
}

void MapData::add_plane_observation(Id kf_id, Id plane_id, int index) {
  KeyFrame* kf = keyframe(kf_id);
  MapPlane* p = plane(plane_id);
  if (!kf || !p) throw std::out_of_range("map: add_plane_observation of an unknown keyframe or plane");
  if (p->observations.count(kf_id)) return;
  const auto slot = static_cast<std::size_t>(index);
  if (slot < kf->plane_ids.size() && kf->plane_ids[slot] != kNoId && kf->plane_ids[slot] != plane_id) {
    erase_plane_observation(kf_id, kf->plane_ids[slot]);
    p = plane(plane_id);
  }
  set_slot(kf->plane_ids, index, plane_id);
  p->observations[kf_id] = index;
  if (p->first_keyframe == kNoId) p->first_keyframe = kf_id;
}

void MapData::erase_point_observation(Id kf_id, Id point_id) {
  MapPoint* p = point(point_id);
  if (!p) return;
  auto it = p->observations.find(kf_id);
  if (it == p->observations.end()) return;
  if (KeyFrame* kf = keyframe(kf_id)) {
    const auto slot = static_cast<std::size_t>(it->second);
    if (slot < kf->point_ids.size() && kf->point_ids[slot] == point_id) kf->point_ids[slot] = kNoId;
  }
  p->observations.erase(it);
  if (p->observations.empty()) {
    points_.erase(point_id);
    return;
  }
  if (p->reference_keyframe == kf_id) p->reference_keyframe = p->observations.begin()->first;
}

void MapData::erase_line_observation(Id kf_id, Id line_id) {
  MapLine* l = line(line_id);
  if (!l) return;
  auto it = l->observations.find(kf_id);
  if (it == l->observations.end()) return;
  if (KeyFrame* kf = keyframe(kf_id)) {
    const auto slot = static_cast<std::size_t>(it->second);
    if (slot < kf->line_ids.size() && kf->line_ids[slot] == line_id) kf->line_ids[slot] = kNoId;
  }
  l->observations.erase(it);
  if (l->observations.empty()) lines_.erase(line_id);
}

void MapData::erase_plane_observation(Id kf_id, Id plane_id) {
  MapPlane* p = plane(plane_id);
  if (!p) return;
  auto it = p->observations.find(kf_id);
  if (it == p->observations.end()) return;
  if (KeyFrame* kf = keyframe(kf_id)) {
    const auto slot = static_cast<std::size_t>(it->second);
    if (slot < kf->plane_ids.size() && kf->plane_ids[slot] == plane_id) kf->plane_ids[slot] = kNoId;
  }
  p->observations.erase(it);
  if (p->observations.empty()) planes_.erase(plane_id);
}

void MapData::replace_point(Id from, Id into) {
  if (from == into) return;
  MapPoint* f = point(from);
  MapPoint* t = point(into);
  if (!f || !t) return;
  const auto observations = f->observations;
  t->visible += f->visible;
  t->found += f->found;
  for (const auto& [kf_id, index] : observations) {
    KeyFrame* kf = keyframe(kf_id);
    if (!kf) continue;
    const auto slot = static_cast<std::size_t>(index);
    if (slot < kf->point_ids.size()) kf->point_ids[slot] = kNoId;
    if (!t->observations.count(kf_id)) {
      set_slot(kf->point_ids, index, into);
      t->observations[kf_id] = index;
    }
  }
  points_.erase(from);
}

void MapData::update_point(Id point_id) {
  MapPoint* p = point(point_id);
  if (!p || p->observations.empty()) return;
  std::vector<Descriptor> descriptors;
  descriptors.reserve(p->observations.size());
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  for (const auto& [kf_id, index] : p->observations) {
    const KeyFrame* kf = keyframe(kf_id);
    if (!kf || !kf->features) continue;
    const auto slot = static_cast<std::size_t>(index);
    if (slot < kf->features->point_descriptors.size()) descriptors.push_back(kf->features->point_descriptors[slot]);
    const Eigen::Vector3d ray = p->position_world_m - kf->T_world_camera.translation();
    if (ray.norm() > 1e-9) normal += ray.normalized();
  }
  if (!descriptors.empty()) p->descriptor = representative(descriptors);
  if (normal.norm() > 1e-9) p->normal_world = normal.normalized();
  const KeyFrame* ref = keyframe(p->reference_keyframe);
  if (ref && ref->features) {
    const int index = p->observations.count(ref->id) ? p->observations.at(ref->id) : -1;
    if (index >= 0 && static_cast<std::size_t>(index) < ref->features->points.size()) {
      const double distance = (p->position_world_m - ref->T_world_camera.translation()).norm();
      const double level_scale = ref->features->points[static_cast<std::size_t>(index)].scale;
      p->max_distance_m = distance * level_scale;
      p->min_distance_m = p->max_distance_m / std::pow(pyramid_.scale_factor, pyramid_.levels - 1);
    }
  }
}

void MapData::update_covisibility(Id kf_id, int min_shared) {
  KeyFrame* kf = keyframe(kf_id);
  if (!kf) return;
  std::map<Id, int> counts;
  const auto count = [&](const std::vector<Id>& ids, const auto& container) {
    for (Id id : ids) {
      if (id == kNoId) continue;
      auto it = container.find(id);
      if (it == container.end()) continue;
      for (const auto& obs : it->second.observations) {
        if (obs.first != kf_id) ++counts[obs.first];
      }
    }
  };
  count(kf->point_ids, points_);
  count(kf->line_ids, lines_);
  count(kf->plane_ids, planes_);
  // Drop the old edges on the other side.
  for (const auto& [other, w] : kf->covisibility) {
    (void)w;
    if (KeyFrame* o = keyframe(other)) o->covisibility.erase(kf_id);
  }
  kf->covisibility.clear();
  Id best = kNoId;
  int best_count = 0;
  for (const auto& [other, c] : counts) {
    if (!keyframe(other)) continue;
    if (c > best_count) {
      best_count = c;
      best = other;
    }
    if (c >= min_shared) kf->covisibility[other] = c;
  }
  if (kf->covisibility.empty() && best != kNoId) kf->covisibility[best] = best_count;
  for (const auto& [other, c] : kf->covisibility) keyframe(other)->covisibility[kf_id] = c;
}

std::vector<Id> MapData::best_covisible(Id kf_id, std::size_t n) const {
  const KeyFrame* kf = keyframe(kf_id);
  if (!kf) return {};
  std::vector<std::pair<int, Id>> edges;
  edges.reserve(kf->covisibility.size());
  for (const auto& [other, w] : kf->covisibility) edges.emplace_back(w, other);
  std::sort(edges.begin(), edges.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first > b.first : a.second > b.second;
  });
  std::vector<Id> out;
  for (std::size_t i = 0; i < edges.size() && i < n; ++i) out.push_back(edges[i].second);
  return out;
}

int MapData::cull_landmarks(Id current_kf, const CullingOptions& o) {
  const KeyFrame* cur = keyframe(current_kf);
  if (!cur) return 0;
  const int now = cur->seq;
  std::vector<Id> bad_points, bad_lines;
  for (const auto& [id, p] : points_) {
    if (p.created_seq < 0 || now - p.created_seq > o.grace_keyframes + 1) continue;  // established
    if (p.found_ratio() < o.min_found_ratio) bad_points.push_back(id);
    else if (now - p.created_seq >= o.grace_keyframes &&
             static_cast<int>(p.observations.size()) < o.min_observations) bad_points.push_back(id);
  }
  for (const auto& [id, l] : lines_) {
    if (l.created_seq < 0 || now - l.created_seq > o.grace_keyframes + 1) continue;
    if (l.found_ratio() < o.min_found_ratio) bad_lines.push_back(id);
    else if (now - l.created_seq >= o.grace_keyframes &&
             static_cast<int>(l.observations.size()) < o.min_observations) bad_lines.push_back(id);
  }
  for (Id id : bad_points) {
    const auto observations = points_.at(id).observations;
    for (const auto& obs : observations) erase_point_observation(obs.first, id);
    points_.erase(id);
  }
  for (Id id : bad_lines) {
    const auto observations = lines_.at(id).observations;
    for (const auto& obs : observations) erase_line_observation(obs.first, id);
    lines_.erase(id);
  }
  return static_cast<int>(bad_points.size() + bad_lines.size());
}

std::vector<Id> MapData::cull_keyframes(Id current_kf, const CullingOptions& o) {
  std::vector<Id> erased;
  if (!keyframe(current_kf)) return erased;
  for (Id kf_id : best_covisible(current_kf, keyframes_.size())) {
    const KeyFrame* kf = keyframe(kf_id);
    if (!kf || kf->fixed || kf_id == current_kf || !kf->features) continue;
    int landmarks = 0, redundant = 0;
    for (std::size_t i = 0; i < kf->point_ids.size(); ++i) {
      const MapPoint* p = point(kf->point_ids[i]);
      if (!p) continue;
      const KeyPointObs& obs = kf->features->points[i];
      if (obs.depth_m <= 0.0 || obs.depth_m > o.redundant_max_depth_m) continue;
      ++landmarks;
      int observers = 0;
      for (const auto& [other_id, index] : p->observations) {
        if (other_id == kf_id) continue;
        const KeyFrame* other = keyframe(other_id);
        if (!other || !other->features) continue;
        const int other_octave = other->features->points[static_cast<std::size_t>(index)].octave;
        if (other_octave <= obs.octave + 1 && ++observers >= o.redundant_observers) break;
      }
      if (observers >= o.redundant_observers) ++redundant;
    }
    if (landmarks >= o.redundant_min_landmarks &&
        static_cast<double>(redundant) > o.redundant_ratio * static_cast<double>(landmarks)) {
      erase_keyframe(kf_id);
      erased.push_back(kf_id);
    }
  }
  return erased;
}

void MapData::erase_keyframe(Id kf_id) {
  KeyFrame* kf = keyframe(kf_id);
  if (!kf) return;
  const auto point_ids = kf->point_ids;
  const auto line_ids = kf->line_ids;
  const auto plane_ids = kf->plane_ids;
  for (Id id : point_ids) {
    if (id != kNoId) erase_point_observation(kf_id, id);
  }
  for (Id id : line_ids) {
    if (id != kNoId) erase_line_observation(kf_id, id);
  }
  for (Id id : plane_ids) {
    if (id != kNoId) erase_plane_observation(kf_id, id);
  }
  kf = keyframe(kf_id);
  const auto neighbours = kf->covisibility;
  keyframes_.erase(kf_id);
  for (const auto& [other, w] : neighbours) {
    (void)w;
    if (keyframes_.count(other)) update_covisibility(other);
  }
}

}  // namespace slam::map
