#include "local_mapper.hpp"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <unordered_map>

#include "slam/planes/manhattan.hpp"
#include "triangulation.hpp"

namespace slam::rgbd::internal {

LocalMapper::LocalMapper(const OmffOptions& options, std::shared_ptr<map::Map> map, const Pinhole& K)
    : options_(options), map_(std::move(map)), K_(K) {
  if (!options_.synchronous) thread_ = std::thread([this] { run(); });
}

LocalMapper::~LocalMapper() { finish(); }

void LocalMapper::insert(map::Id kf) {
  if (options_.synchronous) {
    process(kf);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    queue_.push_back(kf);
  }
  cv_.notify_one();
}

bool LocalMapper::idle() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return queue_.empty() && !busy_;
}

std::size_t LocalMapper::queued() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return queue_.size() + (busy_ ? 1 : 0);
}

void LocalMapper::set_world_manhattan(const Eigen::Matrix3d& R) {
  std::lock_guard<std::mutex> lock(mutex_);
  R_world_manhattan_ = R;
}

void LocalMapper::finish() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void LocalMapper::run() {
  for (;;) {
    map::Id kf = map::kNoId;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stop_ and drained
      // When keyframes pile up, only the newest gets bundle adjustment; the others are culled.
      kf = queue_.front();
      queue_.pop_front();
      busy_ = true;
    }
    process(kf);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      busy_ = false;
    }
  }
}

void LocalMapper::process(map::Id kf) {
  const bool exists = map_->write([&](map::MapData& m) {
    if (!m.keyframe(kf)) return false;
    m.cull_landmarks(kf, options_.culling);
    return true;
  });
  if (!exists) return;
  if (options_.triangulate_points) triangulate_new_points(kf);
  local_bundle_adjustment(kf);
  map_->write([&](map::MapData& m) { m.cull_keyframes(kf, options_.culling); });
}

int LocalMapper::triangulate_new_points(map::Id kf_id) {
  // Copy the candidates of the keyframe and of its neighbours (its best covisible keyframes, and
  // the keyframes just before it, which a fresh keyframe on sparse texture may share nothing with
  // yet) under the lock; match and triangulate without it.
  TriangulationView view;
  std::vector<TriangulationView> neighbours;
  map_->read([&](const map::MapData& m) {
    const map::KeyFrame* kf = m.keyframe(kf_id);
    if (!kf) return;
    view = triangulation_view(*kf);
    std::vector<map::Id> ids = m.best_covisible(kf_id, static_cast<std::size_t>(options_.triangulation_keyframes));
    auto it = m.keyframes().find(kf_id);
    for (int n = 0; n < 2 && it != m.keyframes().begin(); ++n) {
      --it;
      if (std::find(ids.begin(), ids.end(), it->first) == ids.end()) ids.push_back(it->first);
    }
    for (map::Id id : ids) {
      if (const map::KeyFrame* k = m.keyframe(id)) neighbours.push_back(triangulation_view(*k));
    }
  });
  if (view.keypoints.empty()) return 0;
  TriangulationOptions to;
  to.point_sigma_px = options_.point_sigma_px;
  to.scale_factor = options_.orb.scale_factor;
  struct New {
    map::Id other;
    TriangulatedPoint point;
  };
  std::vector<New> found;
  std::vector<bool> taken(view.keypoints.size(), false);
  for (const TriangulationView& nb : neighbours) {
    // Candidates of this keyframe already triangulated with an earlier neighbour are not offered
    // again.
    TriangulationView rest;
    rest.keyframe = view.keyframe;
    rest.T_camera_world = view.T_camera_world;
    for (std::size_t i = 0; i < view.keypoints.size(); ++i) {
      if (taken[i]) continue;
      rest.index.push_back(view.index[i]);
      rest.keypoints.push_back(view.keypoints[i]);
      rest.descriptors.push_back(view.descriptors[i]);
    }
    for (const TriangulatedPoint& p : triangulate(rest, nb, K_, to)) {
      found.push_back({nb.keyframe, p});
      for (std::size_t i = 0; i < view.index.size(); ++i) {
        if (view.index[i] == p.index_a) taken[i] = true;
      }
    }
  }
  if (found.empty()) return 0;
  int created = 0;
  map_->write([&](map::MapData& m) {
    map::KeyFrame* kf = m.keyframe(kf_id);
    if (!kf || !kf->features) return;
    std::set<map::Id> touched_keyframes;
    for (const New& n : found) {
      map::KeyFrame* other = m.keyframe(n.other);
      const auto ia = static_cast<std::size_t>(n.point.index_a), ib = static_cast<std::size_t>(n.point.index_b);
      // Tracking or another pass may have given either keypoint a point meanwhile.
      if (!other || ia >= kf->point_ids.size() || ib >= other->point_ids.size() || kf->point_ids[ia] != map::kNoId ||
          other->point_ids[ib] != map::kNoId) {
        continue;
      }
      map::MapPoint p;
      p.position_world_m = n.point.p_world_m;
      p.descriptor = kf->features->point_descriptors[ia];
      const map::Id pid = m.add_point(std::move(p));
      m.add_point_observation(kf_id, pid, n.point.index_a);
      m.add_point_observation(n.other, pid, n.point.index_b);
      m.update_point(pid);
      touched_keyframes.insert(n.other);
      ++created;
    }
    m.update_covisibility(kf_id);
    for (map::Id id : touched_keyframes) m.update_covisibility(id);
  });
  triangulated_ += created;
  return created;
}

namespace {

struct PointObsCopy {
  map::Id kf, point;
  Eigen::Vector2d uv;
  double sigma;
  double depth;
};
struct LineObsCopy {
  map::Id kf, line;
  Eigen::Vector3d coeffs;
};
struct PlaneObsCopy {
  map::Id kf, plane;
  Eigen::Vector3d n;
  double d;
  Eigen::Matrix3d information;
};

}  // namespace

int LocalMapper::local_bundle_adjustment(map::Id kf_id) {
  std::optional<Eigen::Matrix3d> R_wm;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    R_wm = R_world_manhattan_;
  }
  // --- copy the local problem under the map lock -----------------------------------------
  std::unordered_map<map::Id, std::array<double, 7>> poses;
  std::set<map::Id> fixed;
  std::unordered_map<map::Id, Eigen::Vector3d> points;
  std::unordered_map<map::Id, std::array<double, 6>> lines;
  std::unordered_map<map::Id, std::array<double, 4>> planes;
  std::vector<PointObsCopy> pobs;
  std::vector<LineObsCopy> lobs;
  std::vector<PlaneObsCopy> qobs;
  std::vector<std::pair<map::Id, Eigen::Matrix3d>> manhattan;
  const double sigma0 = options_.point_sigma_px;
  const double line_sigma = options_.line_sigma_px;
  const bool ok = map_->read([&](const map::MapData& m) {
    const map::KeyFrame* kf = m.keyframe(kf_id);
    if (!kf) return false;
    std::vector<map::Id> local = m.best_covisible(kf_id, static_cast<std::size_t>(options_.local_ba_keyframes - 1));
    local.push_back(kf_id);
    const auto add_pose = [&](const map::KeyFrame& k) {
      std::array<double, 7> b;
      pose_to_block(k.T_world_camera.inverse(), b.data());
      poses.emplace(k.id, b);
    };
    for (map::Id id : local) {
      const map::KeyFrame* k = m.keyframe(id);
      if (!k) continue;
      add_pose(*k);
      if (k->fixed) fixed.insert(id);
      for (map::Id p : k->point_ids) {
        if (const map::MapPoint* mp = m.point(p)) points.emplace(p, mp->position_world_m);
      }
      for (map::Id l : k->line_ids) {
        if (const map::MapLine* ml = m.line(l)) {
          lines.emplace(l, std::array<double, 6>{ml->start_world_m.x(), ml->start_world_m.y(), ml->start_world_m.z(),
                                                 ml->end_world_m.x(), ml->end_world_m.y(), ml->end_world_m.z()});
        }
      }
      for (map::Id q : k->plane_ids) {
        if (const map::MapPlane* mq = m.plane(q)) {
          planes.emplace(q, std::array<double, 4>{mq->normal_world.x(), mq->normal_world.y(), mq->normal_world.z(),
                                                  mq->offset_m});
        }
      }
      if (R_wm && k->features && k->features->R_camera_manhattan) {
        manhattan.emplace_back(id, *k->features->R_camera_manhattan);
      }
    }
    // Every observation of those landmarks; keyframes outside the local set stay fixed.
    const auto observe = [&](map::Id kf_obs) -> const map::KeyFrame* {
      const map::KeyFrame* k = m.keyframe(kf_obs);
      if (!k || !k->features) return nullptr;
      if (!poses.count(kf_obs)) {
        if (fixed.size() >= 20 && !poses.count(kf_obs)) return nullptr;  // enough anchors
        add_pose(*k);
        fixed.insert(kf_obs);
      }
      return k;
    };
    for (const auto& [pid, pos] : points) {
      (void)pos;
      for (const auto& [ko, index] : m.point(pid)->observations) {
        const map::KeyFrame* k = observe(ko);
        if (!k) continue;
        const auto& o = k->features->points[static_cast<std::size_t>(index)];
        pobs.push_back({ko, pid, o.uv_px, sigma0 * o.scale, o.depth_m});
      }
    }
    for (const auto& [lid, ends] : lines) {
      (void)ends;
      for (const auto& [ko, index] : m.line(lid)->observations) {
        const map::KeyFrame* k = observe(ko);
        if (!k) continue;
        lobs.push_back({ko, lid, k->features->lines[static_cast<std::size_t>(index)].coeffs});
      }
    }
    for (const auto& [qid, pl] : planes) {
      (void)pl;
      for (const auto& [ko, index] : m.plane(qid)->observations) {
        const map::KeyFrame* k = observe(ko);
        if (!k) continue;
        const auto& o = k->features->planes[static_cast<std::size_t>(index)];
        qobs.push_back({ko, qid, o.normal_camera, o.offset_m, o.information});
      }
    }
    return true;
  });
  if (!ok || poses.size() - fixed.size() == 0) return 0;

  // --- solve without the lock ---------------------------------------------------------------
  ceres::Problem::Options po;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  PoseManifold pose_manifold;
  ceres::ProductManifold<ceres::SphereManifold<3>, ceres::EuclideanManifold<1>> plane_manifold;
  ceres::HuberLoss huber2(std::sqrt(5.991)), huber3(std::sqrt(7.815));
  for (auto& [id, b] : poses) {
    problem.AddParameterBlock(b.data(), 7, &pose_manifold);
    if (fixed.count(id)) problem.SetParameterBlockConstant(b.data());
  }
  std::vector<ceres::ResidualBlockId> pres, lres, qres;
  std::vector<int> pdim;
  for (const auto& o : pobs) {
    if (o.depth > 0.0 && o.depth <= options_.close_depth_m) {
      const double sz = options_.depth_sigma_factor * options_.planes.noise.sigma_m(o.depth);
      pres.push_back(problem.AddResidualBlock(new RgbdPointResidual(K_, o.uv, 1.0 / o.sigma, o.depth, 1.0 / sz),
                                              &huber3, poses[o.kf].data(), points[o.point].data()));
      pdim.push_back(3);
    } else {
      pres.push_back(problem.AddResidualBlock(new PointResidual(K_, o.uv, 1.0 / o.sigma), &huber2, poses[o.kf].data(),
                                              points[o.point].data()));
      pdim.push_back(2);
    }
  }
  for (const auto& o : lobs) {
    lres.push_back(problem.AddResidualBlock(new LineResidual(K_, o.coeffs, 1.0 / line_sigma), &huber2,
                                            poses[o.kf].data(), lines[o.line].data()));
  }
  for (const auto& o : qobs) {
    qres.push_back(problem.AddResidualBlock(new PlaneResidual(o.n, o.d, o.information), &huber3, poses[o.kf].data(),
                                            planes[o.plane].data()));
  }
  for (auto& [id, b] : planes) problem.SetManifold(b.data(), &plane_manifold);
  for (const auto& [id, R_cm] : manhattan) {
    if (fixed.count(id)) continue;
    const Eigen::Isometry3d T_cw = block_to_pose(poses[id].data());
    const Eigen::Matrix3d R_cm_ref = T_cw.linear() * *R_wm;
    const Eigen::Matrix3d R_cm_obs = planes::closest_axis_relabelling(R_cm, R_cm_ref);
    if (planes::rotation_angle_rad(R_cm_obs, R_cm_ref) > 0.15) continue;
    problem.AddResidualBlock(new ManhattanResidual(R_cm_obs, *R_wm, 1.0 / options_.manhattan_sigma_rad), &huber3,
                             poses[id].data());
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_SCHUR;
  so.max_num_iterations = options_.local_ba_iterations;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (!summary.IsSolutionUsable()) return 0;

  // Outlier observations: chi2 above the threshold, or points behind the camera.
  const auto chi2 = [&](ceres::ResidualBlockId id, int dim) {
    double r[3] = {0, 0, 0};
    double cost = 0.0;
    problem.EvaluateResidualBlock(id, false, &cost, r, nullptr);
    double s = 0.0;
    for (int i = 0; i < dim; ++i) s += r[i] * r[i];
    return s;
  };
  std::vector<std::pair<map::Id, map::Id>> bad_points, bad_lines, bad_planes;
  for (std::size_t i = 0; i < pobs.size(); ++i) {
    const Eigen::Isometry3d T_cw = block_to_pose(poses[pobs[i].kf].data());
    const Eigen::Vector3d pc = T_cw * points[pobs[i].point];
    if (pc.z() <= 0.05 || chi2(pres[i], pdim[i]) > (pdim[i] == 3 ? 7.815 : 5.991)) bad_points.emplace_back(pobs[i].kf, pobs[i].point);
  }
  for (std::size_t i = 0; i < lobs.size(); ++i) {
    if (chi2(lres[i], 2) > 5.991) bad_lines.emplace_back(lobs[i].kf, lobs[i].line);
  }
  for (std::size_t i = 0; i < qobs.size(); ++i) {
    if (chi2(qres[i], 3) > 7.815 * 4.0) bad_planes.emplace_back(qobs[i].kf, qobs[i].plane);
  }

  // --- write back under the lock -------------------------------------------------------------
  map_->write([&](map::MapData& m) {
    for (const auto& [kf, p] : bad_points) m.erase_point_observation(kf, p);
    for (const auto& [kf, l] : bad_lines) m.erase_line_observation(kf, l);
    for (const auto& [kf, q] : bad_planes) m.erase_plane_observation(kf, q);
    for (const auto& [id, b] : poses) {
      if (fixed.count(id)) continue;
      if (map::KeyFrame* k = m.keyframe(id)) k->T_world_camera = block_to_pose(b.data()).inverse();
    }
    for (const auto& [id, p] : points) {
      if (map::MapPoint* mp = m.point(id)) {
        mp->position_world_m = p;
        m.update_point(id);
      }
    }
    for (const auto& [id, e] : lines) {
      if (map::MapLine* ml = m.line(id)) {
        ml->start_world_m = Eigen::Vector3d(e[0], e[1], e[2]);
        ml->end_world_m = Eigen::Vector3d(e[3], e[4], e[5]);
      }
    }
    for (const auto& [id, q] : planes) {
      if (map::MapPlane* mq = m.plane(id)) {
        mq->normal_world = Eigen::Vector3d(q[0], q[1], q[2]).normalized();
        mq->offset_m = q[3];
      }
    }
  });
  return static_cast<int>(bad_points.size() + bad_lines.size() + bad_planes.size());
}

}  // namespace slam::rgbd::internal
