#include "slam/planes/manhattan.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <numeric>

namespace slam::planes {

namespace {

struct Dir {
  Eigen::Vector3d d;
  double w;
  bool is_plane;
};

// Mean-shift on the sphere with antipodal points identified, flat kernel of half-width
// `bandwidth`: each seed moves to the normalized weighted mean of the sign-aligned directions
// within the kernel until it stops moving.
Eigen::Vector3d mean_shift(const std::vector<Dir>& dirs, Eigen::Vector3d m, double cos_bw) {
  for (int it = 0; it < 30; ++it) {
    Eigen::Vector3d acc = Eigen::Vector3d::Zero();
    for (const Dir& x : dirs) {
      const double c = m.dot(x.d);
      if (std::abs(c) < cos_bw) continue;
      acc += (c >= 0.0 ? x.w : -x.w) * x.d;
    }
    if (acc.squaredNorm() < 1e-30) return m;
    const Eigen::Vector3d next = acc.normalized();
    const double moved = 1.0 - std::abs(next.dot(m));
    m = next;
    if (moved < 1e-10) break;
  }
  return m;
}

double inlier_weight(const std::vector<Dir>& dirs, const Eigen::Matrix3d& R, double cos_in) {
  double total = 0.0;
  for (const Dir& x : dirs) {
    const Eigen::Vector3d c = (R.transpose() * x.d).cwiseAbs();
    if (c.maxCoeff() >= cos_in) total += x.w;
  }
  return total;
}

// Nearest rotation to A in the Frobenius sense, i.e. argmax_R trace(R^T A): U diag(1,1,det) V^T.
Eigen::Matrix3d nearest_rotation(const Eigen::Matrix3d& A) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0.0 ? -1.0 : 1.0;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

// The 24 proper signed permutation matrices.
const std::vector<Eigen::Matrix3d>& cube_group() {
  static const std::vector<Eigen::Matrix3d> group = [] {
    std::vector<Eigen::Matrix3d> g;
    std::array<int, 3> perm = {0, 1, 2};
    do {
      for (int signs = 0; signs < 8; ++signs) {
        Eigen::Matrix3d P = Eigen::Matrix3d::Zero();
        for (int c = 0; c < 3; ++c) P(perm[c], c) = (signs >> c) & 1 ? -1.0 : 1.0;
        if (P.determinant() > 0.0) g.push_back(P);
      }
    } while (std::next_permutation(perm.begin(), perm.end()));
    return g;
  }();
  return group;
}

Eigen::Matrix3d best_relabelling(const Eigen::Matrix3d& R_new, const Eigen::Matrix3d& R_ref) {
  const Eigen::Matrix3d M = R_ref.transpose() * R_new;
  double best = -1e300;
  Eigen::Matrix3d best_P = Eigen::Matrix3d::Identity();
  for (const Eigen::Matrix3d& P : cube_group()) {
    const double tr = (M * P).trace();
    if (tr > best) {
      best = tr;
      best_P = P;
    }
  }
  return best_P;
}

}  // namespace

std::optional<ManhattanFrame> estimate_manhattan_frame(
    std::span<const WeightedDirection> line_directions,
    std::span<const WeightedDirection> plane_normals, const ManhattanOptions& options) {
  std::vector<Dir> dirs;
  dirs.reserve(line_directions.size() + plane_normals.size());
  auto add = [&](std::span<const WeightedDirection> in, bool is_plane) {
    for (const WeightedDirection& x : in) {
      const double nrm = x.direction.norm();
      if (!(nrm > 1e-12) || !std::isfinite(nrm) || !(x.weight > 0.0) || !std::isfinite(x.weight))
        continue;
      dirs.push_back({x.direction / nrm, x.weight, is_plane});
    }
  };
  add(line_directions, false);
  add(plane_normals, true);
  if (dirs.size() < 2) return std::nullopt;

  const double cos_bw = std::cos(options.mean_shift_bandwidth_rad);
  const double cos_in = std::cos(options.inlier_angle_rad);
  const double sin_orth = std::sin(options.orthogonality_tolerance_rad);

  // 1. Modes: mean-shift from every direction (the heaviest 200 as seeds), merged when closer
  //    than half the bandwidth; each mode's weight is its inlier weight.
  std::vector<int> seeds(dirs.size());
  std::iota(seeds.begin(), seeds.end(), 0);
  std::stable_sort(seeds.begin(), seeds.end(),
                   [&](int a, int b) { return dirs[a].w > dirs[b].w; });
  if (seeds.size() > 200) seeds.resize(200);
  const double cos_merge = std::cos(0.5 * options.mean_shift_bandwidth_rad);
  std::vector<Eigen::Vector3d> modes;
  std::vector<double> mode_weight;
  for (int i : seeds) {
    const Eigen::Vector3d m = mean_shift(dirs, dirs[i].d, cos_bw);
    bool dup = false;
    for (const auto& x : modes)
      if (std::abs(x.dot(m)) > cos_merge) {
        dup = true;
        break;
      }
    if (dup) continue;
    double wsum = 0.0;
    for (const Dir& x : dirs)
      if (std::abs(x.d.dot(m)) >= cos_in) wsum += x.w;
    modes.push_back(m);
    mode_weight.push_back(wsum);
  }
  std::vector<int> order(modes.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return mode_weight[a] > mode_weight[b]; });
  if (order.size() > 16) order.resize(16);

  // 2. Hypotheses from near-orthogonal pairs of modes; the largest inlier weight wins.
  double best_score = -1.0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  for (std::size_t a = 0; a < order.size(); ++a) {
    for (std::size_t b = a + 1; b < order.size(); ++b) {
      const Eigen::Vector3d& ma = modes[order[a]];
      const Eigen::Vector3d& mb = modes[order[b]];
      if (std::abs(ma.dot(mb)) > sin_orth) continue;
      Eigen::Matrix3d H;
      H.col(0) = ma;
      H.col(1) = (mb - ma.dot(mb) * ma).normalized();
      H.col(2) = H.col(0).cross(H.col(1));
      const double score = inlier_weight(dirs, H, cos_in);
      if (score > best_score + 1e-12) {
        best_score = score;
        R = H;
      }
    }
  }
  if (best_score < 0.0) return std::nullopt;

  // 3. Re-assign and re-orthogonalize: R = U V^T of sum_i w_i s_i d_i e_k(i)^T.
  ManhattanFrame f;
  auto assign = [&](const Eigen::Matrix3d& Rc, Eigen::Matrix3d* A) {
    f = ManhattanFrame{};
    A->setZero();
    double wsum = 0.0, e2 = 0.0;
    for (const Dir& x : dirs) {
      const Eigen::Vector3d c = Rc.transpose() * x.d;
      Eigen::Index k = 0;
      c.cwiseAbs().maxCoeff(&k);
      const double ck = std::abs(c(k));
      if (ck < cos_in) continue;
      const double sgn = c(k) >= 0.0 ? 1.0 : -1.0;
      A->col(k) += x.w * sgn * x.d;
      f.support_count[k] += 1;
      f.support_weight[k] += x.w;
      (x.is_plane ? f.plane_inliers : f.line_inliers) += 1;
      const double ang = std::acos(std::min(ck, 1.0));
      e2 += x.w * ang * ang;
      wsum += x.w;
    }
    f.residual_rad = wsum > 0.0 ? std::sqrt(e2 / wsum) : 0.0;
  };
  Eigen::Matrix3d A;
  for (int round = 0; round < std::max(options.refine_rounds, 0); ++round) {
    assign(R, &A);
    R = nearest_rotation(A);
  }
  assign(R, &A);
  f.R_camera_manhattan = R;
  for (int k = 0; k < 3; ++k)
    if (f.support_count[k] >= options.min_axis_support &&
        f.support_weight[k] >= options.min_axis_weight && f.support_weight[k] > 0.0)
      ++f.supported_axes;
  if (f.supported_axes < 2) return std::nullopt;

  // 4. Axis order by support weight (stable), det kept +1 by flipping the last axis if needed.
  std::array<int, 3> idx = {0, 1, 2};
  std::stable_sort(idx.begin(), idx.end(),
                   [&](int a, int b) { return f.support_weight[a] > f.support_weight[b]; });
  ManhattanFrame g = f;
  for (int c = 0; c < 3; ++c) {
    g.R_camera_manhattan.col(c) = f.R_camera_manhattan.col(idx[c]);
    g.support_count[c] = f.support_count[idx[c]];
    g.support_weight[c] = f.support_weight[idx[c]];
  }
  if (g.R_camera_manhattan.determinant() < 0.0) g.R_camera_manhattan.col(2) *= -1.0;
  return g;
}

std::vector<WeightedDirection> plane_normal_directions(std::span<const Plane> planes) {
  std::vector<WeightedDirection> out;
  out.reserve(planes.size());
  for (const Plane& p : planes)
    out.push_back({p.normal, std::sqrt(static_cast<double>(std::max(p.inlier_count, 1)))});
  return out;
}

Eigen::Matrix3d closest_axis_relabelling(const Eigen::Matrix3d& R_new,
                                         const Eigen::Matrix3d& R_reference) {
  return R_new * best_relabelling(R_new, R_reference);
}

ManhattanFrame align_to_reference(const ManhattanFrame& frame,
                                  const Eigen::Matrix3d& R_camera_manhattan_reference) {
  const Eigen::Matrix3d P = best_relabelling(frame.R_camera_manhattan, R_camera_manhattan_reference);
  ManhattanFrame out = frame;
  out.R_camera_manhattan = frame.R_camera_manhattan * P;
  // Column c of the result is column r of the input where P(r, c) = +-1.
  for (int c = 0; c < 3; ++c) {
    Eigen::Index r = 0;
    P.col(c).cwiseAbs().maxCoeff(&r);
    out.support_count[c] = frame.support_count[r];
    out.support_weight[c] = frame.support_weight[r];
  }
  return out;
}

double rotation_angle_rad(const Eigen::Matrix3d& R_a, const Eigen::Matrix3d& R_b) {
  const Eigen::Matrix3d D = R_a.transpose() * R_b;
  const double c = std::clamp(0.5 * (D.trace() - 1.0), -1.0, 1.0);
  // atan2 form for accuracy near 0: sin = |vee(D - D^T)| / 2.
  const Eigen::Vector3d v(D(2, 1) - D(1, 2), D(0, 2) - D(2, 0), D(1, 0) - D(0, 1));
  return std::atan2(0.5 * v.norm(), c);
}

}  // namespace slam::planes
