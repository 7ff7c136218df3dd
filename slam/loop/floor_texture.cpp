// The floor's texture as a loop cue (floor_texture.hpp, docs/loop.md "Floor-texture loops").

#include "slam/loop/floor_texture.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "depth_reader.hpp"
#include "slam/features/gray_image.hpp"
#include "slam/geometry/camera.hpp"

namespace slam::loop {

namespace {

// Cells (column c, row r) and body-frame floor points (x, y): x = far - r * res,
// y = half_width - c * res, i.e. point = P cell + p0 with P = -res [[0, 1], [1, 0]].
struct PatchFrame {
  double res, far, half_width;
};

Eigen::Matrix2d rotation(double yaw) {
  Eigen::Matrix2d R;
  R << std::cos(yaw), -std::sin(yaw), std::sin(yaw), std::cos(yaw);
  return R;
}

cv::Mat values_of(const FloorPatch& p) {
  cv::Mat out;
  cv::Mat(p.rows, p.cols, CV_8S, const_cast<std::int8_t*>(p.values.data())).convertTo(out, CV_32F, 1.0 / FloorPatch::kValueScale);
  return out;
}
cv::Mat valid_of(const FloorPatch& p) {
  cv::Mat m(p.rows, p.cols, CV_8U, const_cast<std::uint8_t*>(p.valid.data()));
  return m.clone();
}

// Gaussian blur that ignores the cells outside `mask` (normalized convolution).
cv::Mat masked_blur(const cv::Mat& values, const cv::Mat& maskf, double sigma_cells) {
  cv::Mat num, den;
  cv::GaussianBlur(values.mul(maskf), num, cv::Size(0, 0), sigma_cells, sigma_cells, cv::BORDER_CONSTANT);
  cv::GaussianBlur(maskf, den, cv::Size(0, 0), sigma_cells, sigma_cells, cv::BORDER_CONSTANT);
  cv::Mat out;
  cv::divide(num, cv::max(den, 1e-3), out);
  return out;
}

// Phase correlation of two same-size patches (invalid cells 0), windowed: the peak (the
// normalized cross-power spectrum's inverse summed over the 3 x 3 around its maximum), the
// sub-cell shift s with m(cell) ~ q(cell - s), and the highest value away from the peak.
struct Correlation {
  double response = 0.0;
  double second = 0.0;                                     // its value / the peak's
  Eigen::Vector2d shift = Eigen::Vector2d::Zero();         // (column, row) cells
  Eigen::Vector2d second_shift = Eigen::Vector2d::Zero();  // where the highest other value is
};

Correlation phase_correlate(const cv::Mat& q, const cv::Mat& m, const cv::Mat& window) {
  const int rows = cv::getOptimalDFTSize(q.rows), cols = cv::getOptimalDFTSize(q.cols);
  cv::Mat qp = cv::Mat::zeros(rows, cols, CV_32F), mp = cv::Mat::zeros(rows, cols, CV_32F);
  cv::Mat(q.mul(window)).copyTo(qp(cv::Rect(0, 0, q.cols, q.rows)));
  cv::Mat(m.mul(window)).copyTo(mp(cv::Rect(0, 0, m.cols, m.rows)));
  cv::Mat Q, M, C;
  cv::dft(qp, Q, cv::DFT_COMPLEX_OUTPUT);
  cv::dft(mp, M, cv::DFT_COMPLEX_OUTPUT);
  cv::mulSpectrums(M, Q, C, 0, true);  // M conj(Q)
  std::vector<cv::Mat> planes;
  cv::split(C, planes);
  cv::Mat mag;
  cv::magnitude(planes[0], planes[1], mag);
  mag = cv::max(mag, 1e-9f);
  planes[0] /= mag;
  planes[1] /= mag;
  cv::merge(planes, C);
  cv::Mat r;
  cv::idft(C, r, cv::DFT_REAL_OUTPUT | cv::DFT_SCALE);
  cv::Point peak;
  double peak_value = 0.0;
  cv::minMaxLoc(r, nullptr, &peak_value, nullptr, &peak);
  Correlation out;
  double sum = 0.0, sx = 0.0, sy = 0.0;
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      const int y = (peak.y + dy + rows) % rows, x = (peak.x + dx + cols) % cols;
      const double v = std::max(0.0f, r.at<float>(y, x));
      sum += v;
      sx += v * dx;
      sy += v * dy;
    }
  }
  out.response = sum;
  const double px = peak.x + (sum > 0 ? sx / sum : 0.0), py = peak.y + (sum > 0 ? sy / sum : 0.0);
  out.shift = {px > cols / 2.0 ? px - cols : px, py > rows / 2.0 ? py - rows : py};
  // The highest value farther than 4 cells (circularly) from the peak.
  out.second = -std::numeric_limits<double>::infinity();
  for (int y = 0; y < rows; ++y) {
    const int ddy = std::min(std::abs(y - peak.y), rows - std::abs(y - peak.y));
    for (int x = 0; x < cols; ++x) {
      const int ddx = std::min(std::abs(x - peak.x), cols - std::abs(x - peak.x));
      if (ddx <= 4 && ddy <= 4) continue;
      if (r.at<float>(y, x) > out.second) {
        out.second = r.at<float>(y, x);
        out.second_shift = {x > cols / 2.0 ? x - cols : x, y > rows / 2.0 ? y - rows : y};
      }
    }
  }
  out.second = std::max(0.0, out.second) / std::max(peak_value, 1e-9);
  return out;
}

// The query's cells seen from the match's: cell_q = A cell_m + w (2 x 3, CV_32F for ECC), for the
// query's body at (yaw, t) in the match's body frame.
cv::Mat warp_of(const PatchFrame& f, double yaw, const Eigen::Vector2d& t) {
  // m(g) = Q(R^T (g - t)): cell_q = cell(R^T (point(cell_m) - t)).
  const Eigen::Matrix2d Rt = rotation(yaw).transpose();
  Eigen::Matrix2d P;
  P << 0.0, -f.res, -f.res, 0.0;
  const Eigen::Vector2d p0(f.far, f.half_width);
  const Eigen::Matrix2d Pi = P.inverse();
  const Eigen::Matrix2d A = Pi * Rt * P;
  const Eigen::Vector2d w = Pi * (Rt * (p0 - t) - p0);
  cv::Mat m(2, 3, CV_32F);
  m.at<float>(0, 0) = static_cast<float>(A(0, 0));
  m.at<float>(0, 1) = static_cast<float>(A(0, 1));
  m.at<float>(0, 2) = static_cast<float>(w.x());
  m.at<float>(1, 0) = static_cast<float>(A(1, 0));
  m.at<float>(1, 1) = static_cast<float>(A(1, 1));
  m.at<float>(1, 2) = static_cast<float>(w.y());
  return m;
}

// The inverse of warp_of().
void pose_of(const PatchFrame& f, const cv::Mat& warp, double* yaw, Eigen::Vector2d* t) {
  Eigen::Matrix2d A;
  A << warp.at<float>(0, 0), warp.at<float>(0, 1), warp.at<float>(1, 0), warp.at<float>(1, 1);
  const Eigen::Vector2d w(warp.at<float>(0, 2), warp.at<float>(1, 2));
  Eigen::Matrix2d P;
  P << 0.0, -f.res, -f.res, 0.0;
  const Eigen::Vector2d p0(f.far, f.half_width);
  const Eigen::Matrix2d Rt = P * A * P.inverse();
  *yaw = std::atan2(Rt(0, 1), Rt(0, 0));  // R^T = [[c, s], [-s, c]]
  // w = Pi (Rt (p0 - t) - p0)  =>  t = p0 - Rt^T (P w + p0)
  *t = p0 - Rt.transpose() * (P * w + p0);
}

// Normalized cross-correlation of the match and the query warped onto it, over the cells valid
// in both; `overlap` gets their number.
double overlap_correlation(const cv::Mat& m, const cv::Mat& m_valid, const cv::Mat& q, const cv::Mat& q_valid,
                           const cv::Mat& warp, int* overlap) {
  cv::Mat qw, vw;
  cv::warpAffine(q, qw, warp, m.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, 0);
  cv::warpAffine(q_valid, vw, warp, m.size(), cv::INTER_NEAREST | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, 0);
  double sm = 0, sq = 0, smm = 0, sqq = 0, smq = 0;
  int n = 0;
  for (int r = 0; r < m.rows; ++r) {
    const float* a = m.ptr<float>(r);
    const float* b = qw.ptr<float>(r);
    const std::uint8_t* va = m_valid.ptr<std::uint8_t>(r);
    const std::uint8_t* vb = vw.ptr<std::uint8_t>(r);
    for (int c = 0; c < m.cols; ++c) {
      if (!va[c] || !vb[c]) continue;
      sm += a[c];
      sq += b[c];
      smm += a[c] * a[c];
      sqq += b[c] * b[c];
      smq += a[c] * b[c];
      ++n;
    }
  }
  *overlap = n;
  if (n < 10) return 0.0;
  const double cov = smq - sm * sq / n, vm = smm - sm * sm / n, vq = sqq - sq * sq / n;
  return vm > 0 && vq > 0 ? cov / std::sqrt(vm * vq) : 0.0;
}

// How strongly a patch repeats itself (a tiled floor, a grid of joints): the normalized
// cross-correlation of the patch with itself shifted, at the shift beyond `min_shift` cells with
// at least `min_overlap` of its valid cells overlapping where the (unwhitened) autocorrelation
// per overlapping cell is highest. ~0 for a texture that does not repeat within the patch.
double self_similarity(const cv::Mat& v, const cv::Mat& valid, double min_shift, double min_overlap) {
  const int rows = cv::getOptimalDFTSize(2 * v.rows), cols = cv::getOptimalDFTSize(2 * v.cols);
  cv::Mat vp = cv::Mat::zeros(rows, cols, CV_32F), wp = cv::Mat::zeros(rows, cols, CV_32F);
  v.copyTo(vp(cv::Rect(0, 0, v.cols, v.rows)));
  cv::Mat validf;
  valid.convertTo(validf, CV_32F);
  validf.copyTo(wp(cv::Rect(0, 0, v.cols, v.rows)));
  // Zero-padded to twice the size: the correlations are not circular.
  const auto autocorrelation = [](const cv::Mat& x) {
    cv::Mat X, P, r;
    cv::dft(x, X, cv::DFT_COMPLEX_OUTPUT);
    cv::mulSpectrums(X, X, P, 0, true);
    cv::idft(P, r, cv::DFT_REAL_OUTPUT | cv::DFT_SCALE);
    return r;
  };
  const cv::Mat r = autocorrelation(vp), overlap = autocorrelation(wp);
  const double needed = min_overlap * cv::countNonZero(valid);
  double best = -1.0;
  cv::Point at(0, 0);
  for (int y = 0; y < rows; ++y) {
    const int dy = y > rows / 2 ? y - rows : y;
    for (int x = 0; x < cols; ++x) {
      const int dx = x > cols / 2 ? x - cols : x;
      if (std::hypot(dx, dy) < min_shift || !(overlap.at<float>(y, x) >= needed)) continue;
      const double per_cell = r.at<float>(y, x) / overlap.at<float>(y, x);
      if (per_cell > best) {
        best = per_cell;
        at = cv::Point(dx, dy);
      }
    }
  }
  if (best <= 0.0) return 0.0;
  cv::Mat shift = (cv::Mat_<float>(2, 3) << 1, 0, static_cast<float>(-at.x), 0, 1, static_cast<float>(-at.y));
  int unused = 0;
  return std::max(0.0, overlap_correlation(v, valid, v, valid, shift, &unused));
}

}  // namespace

void FloorPatch::set_value(std::size_t i, float v) {
  values[i] = static_cast<std::int8_t>(std::clamp(std::lround(v * kValueScale), -127L, 127L));
}

FloorPatch make_floor_patch(const api::Image& color, const api::Image& depth, const api::CameraIntrinsics& camera,
                            const Eigen::Isometry3d& T_body_camera, const FloorPatchOptions& o) {
  FloorPatch patch;
  if (color.empty() || !(o.resolution_m > 0) || !(o.far_m > o.near_m) || !(o.half_width_m > 0) ||
      camera.fx <= 0 || camera.fy <= 0 || camera.width <= 0 || camera.height <= 0 ||
      !T_body_camera.matrix().allFinite()) {
    return patch;
  }
  features::GrayImage gray;
  try {
    features::to_gray(color, &gray);
  } catch (const std::invalid_argument&) {
    return patch;
  }
  if (gray.width != camera.width || gray.height != camera.height) return patch;
  const geometry::PinholeCamera pinhole(camera);
  const bool with_depth = internal::usable_depth(depth, camera);
  const internal::DepthReader depth_at(depth, 0.05, 20.0);
  const int rows = static_cast<int>(std::lround((o.far_m - o.near_m) / o.resolution_m)) + 1;
  const int cols = static_cast<int>(std::lround(2.0 * o.half_width_m / o.resolution_m)) + 1;
  const Eigen::Isometry3d T_camera_body = T_body_camera.inverse();
  const double far_m = T_body_camera.translation().x() + o.far_m;
  cv::Mat values(rows, cols, CV_32F, cv::Scalar(0)), maskf(rows, cols, CV_32F, cv::Scalar(0));
  int floor_cells = 0;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const Eigen::Vector3d p_body(far_m - r * o.resolution_m, o.half_width_m - c * o.resolution_m, 0.0);
      const Eigen::Vector3d p_cam = T_camera_body * p_body;
      if (!(p_cam.z() > 0.05)) continue;
      const auto uv = pinhole.project(p_cam);
      if (!uv || !(uv->x() >= 0.0 && uv->y() >= 0.0 && uv->x() < gray.width - 1.0 && uv->y() < gray.height - 1.0)) {
        continue;
      }
      if (with_depth) {
        const double z = depth_at.at(static_cast<int>(std::lround(uv->x())), static_cast<int>(std::lround(uv->y())));
        // Something nearer (or farther) than the floor is there; no reading says nothing.
        if (z > 0.0 && std::abs(z - p_cam.z()) > o.floor_tolerance_m) continue;
      }
      const int x0 = static_cast<int>(uv->x()), y0 = static_cast<int>(uv->y());
      const double ax = uv->x() - x0, ay = uv->y() - y0;
      const double v = (1 - ay) * ((1 - ax) * gray.at(x0, y0) + ax * gray.at(x0 + 1, y0)) +
                       ay * ((1 - ax) * gray.at(x0, y0 + 1) + ax * gray.at(x0 + 1, y0 + 1));
      values.at<float>(r, c) = static_cast<float>(v);
      maskf.at<float>(r, c) = 1.0f;
      ++floor_cells;
    }
  }
  patch.floor_fraction = static_cast<double>(floor_cells) / (static_cast<double>(rows) * cols);
  if (patch.floor_fraction < o.min_floor_fraction) return patch;
  // Band-pass: the fine blur takes out the pixel noise, the coarse one the lighting.
  const double fine = o.fine_sigma_m / o.resolution_m;
  const double coarse = o.coarse_sigma_m / o.resolution_m;
  cv::Mat band = masked_blur(values, maskf, fine) - masked_blur(values, maskf, coarse);
  // Cells near the edge of the floor area carry the blur's edge effects: left out, and the
  // values fade in over twice the coarse sigma from there, so that the edge (at the same place
  // of both patches, whatever the floor) does not correlate.
  cv::Mat valid;
  maskf.convertTo(valid, CV_8U);
  const int margin = std::max(1, static_cast<int>(std::ceil(coarse)));
  // (the patch's own border included: beyond it the blurs are one-sided too, and a gradient of
  // the light would leave the same band at the border of every patch)
  cv::erode(valid, valid, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * margin + 1, 2 * margin + 1)),
            cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::Scalar mean, stddev;
  cv::meanStdDev(band, mean, stddev, valid);
  if (!(stddev[0] > 1e-6) || cv::countNonZero(valid) < 100) return patch;
  cv::Mat normalized = (band - mean[0]) / stddev[0];
  cv::Mat distance;
  cv::distanceTransform(valid, distance, cv::DIST_L2, 3);
  const float taper = static_cast<float>(2.0 * coarse);
  normalized.forEach<float>([&](float& v, const int* at) {
    const float d = std::min(1.0f, distance.at<float>(at[0], at[1]) / taper);
    const float w = std::sin(0.5f * static_cast<float>(M_PI) * d);
    v *= w * w;
  });
  patch.rows = rows;
  patch.cols = cols;
  patch.resolution_m = o.resolution_m;
  patch.far_m = far_m;
  patch.half_width_m = o.half_width_m;
  patch.contrast = stddev[0];
  patch.values.resize(static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols));
  for (std::size_t i = 0; i < patch.values.size(); ++i) patch.set_value(i, normalized.at<float>(static_cast<int>(i)));
  patch.valid.assign(valid.begin<std::uint8_t>(), valid.end<std::uint8_t>());
  {
    // At half the resolution (the repeats that matter are longer than the blur): a quarter of
    // the cells.
    cv::Mat half, half_valid;
    cv::resize(values_of(patch), half, cv::Size((cols + 1) / 2, (rows + 1) / 2), 0, 0, cv::INTER_AREA);
    cv::Mat validf;
    valid.convertTo(validf, CV_32F);
    cv::resize(validf, validf, half.size(), 0, 0, cv::INTER_AREA);
    half_valid = validf > 0.99f;
    half.setTo(0.0f, ~half_valid);
    patch.self_similarity =
        self_similarity(half, half_valid / 255, 0.5 * o.min_repeat_shift_m / o.resolution_m, o.min_repeat_overlap_fraction);
  }
  return patch;
}

FloorAlignment align_floor_patches(const FloorPatch& query, const FloorPatch& match, double guess_yaw_rad,
                                   const FloorAlignOptions& o) {
  FloorAlignment out;
  const auto consistent = [](const FloorPatch& p) {
    const auto cells = static_cast<std::size_t>(std::max(0, p.rows)) * static_cast<std::size_t>(std::max(0, p.cols));
    return p.rows > 0 && p.cols > 0 && p.values.size() == cells && p.valid.size() == cells && p.resolution_m > 0;
  };
  if (!consistent(query) || !consistent(match) || query.rows != match.rows || query.cols != match.cols ||
      query.resolution_m != match.resolution_m || query.far_m != match.far_m ||
      query.half_width_m != match.half_width_m || !std::isfinite(guess_yaw_rad) || !(o.yaw_step_rad > 0) ||
      !(o.fine_step_rad > 0) || !(o.yaw_range_rad >= 0)) {
    return out;
  }
  const PatchFrame f{match.resolution_m, match.far_m, match.half_width_m};
  const cv::Mat q = values_of(query), m = values_of(match);
  const cv::Mat q_valid = valid_of(query), m_valid = valid_of(match);
  cv::Mat window;
  cv::createHanningWindow(window, m.size(), CV_32F);
  struct Try {
    double yaw = 0.0;
    Correlation c;
  };
  // The query turned by yaw about the patch's centre c (about the body's origin, 1 m behind,
  // a turn would look much like a sideways shift): Q_c(h) = Q(R^T (h - c) + c), which is
  // warp_of() for t = c - R c.
  const Eigen::Vector2d centre(match.far_m - 0.5 * (match.rows - 1) * match.resolution_m, 0.0);
  const auto turn_about_centre = [&](double yaw) { return Eigen::Vector2d(centre - rotation(yaw) * centre); };
  const auto try_yaw = [&](double yaw) {
    cv::Mat turned;
    cv::warpAffine(q, turned, warp_of(f, yaw, turn_about_centre(yaw)), q.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                   cv::BORDER_CONSTANT, 0);
    return Try{yaw, phase_correlate(turned, m, window)};
  };
  Try best;
  best.c.response = -1.0;
  const int coarse_steps = static_cast<int>(std::floor(o.yaw_range_rad / o.yaw_step_rad + 1e-9));
  for (int k = -coarse_steps; k <= coarse_steps; ++k) {
    const Try t = try_yaw(guess_yaw_rad + k * o.yaw_step_rad);
    if (t.c.response > best.c.response) best = t;
  }
  const int fine_steps = static_cast<int>(std::floor(o.yaw_step_rad / o.fine_step_rad + 1e-9));
  const double coarse_yaw = best.yaw;
  for (int k = -fine_steps; k <= fine_steps; ++k) {
    if (k == 0) continue;
    const Try t = try_yaw(coarse_yaw + k * o.fine_step_rad);
    if (t.c.response > best.c.response) best = t;
  }
  out.response = best.c.response;
  // m(g) ~ Q_c(g - u) with u = P s (s: the shift in cells): m(g) = Q(R^T (g - u - c) + c), so
  // the query's body is at t = u + c - R c in the match's frame.
  const Eigen::Vector2d s = best.c.shift;
  double yaw = best.yaw;
  Eigen::Vector2d t = Eigen::Vector2d(-f.res * s.y(), -f.res * s.x()) + turn_about_centre(yaw);
  cv::Mat warp = warp_of(f, yaw, t);
  // Intensity refinement of heading and shift (ECC); the phase correlation's answer stands
  // when it does not converge.
  try {
    cv::Mat refined = warp.clone();
    cv::findTransformECC(m, q, refined, cv::MOTION_EUCLIDEAN,
                         cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 50, 1e-5), q_valid, 1);
    double yaw2 = 0.0;
    Eigen::Vector2d t2;
    pose_of(f, refined, &yaw2, &t2);
    // ECC may wander off on a weak texture: kept only near the correlation's answer and when it
    // correlates better.
    int unused = 0;
    if (std::isfinite(yaw2) && t2.allFinite() && (t2 - t).norm() < 0.05 && std::abs(yaw2 - yaw) < 2.0 * o.yaw_step_rad &&
        overlap_correlation(m, m_valid, q, q_valid, refined, &unused) >
            overlap_correlation(m, m_valid, q, q_valid, warp, &unused)) {
      yaw = yaw2;
      t = t2;
      warp = refined;
    }
  } catch (const cv::Exception&) {
  }
  int overlap = 0;
  out.correlation = overlap_correlation(m, m_valid, q, q_valid, warp, &overlap);
  // The other alignment the correlation liked best: on a floor that repeats itself (tiles) it
  // fits about as well.
  {
    const Eigen::Vector2d s2 = best.c.second_shift;
    const Eigen::Vector2d t2 = Eigen::Vector2d(-f.res * s2.y(), -f.res * s2.x()) + turn_about_centre(best.yaw);
    int overlap2 = 0;
    const double second = overlap_correlation(m, m_valid, q, q_valid, warp_of(f, best.yaw, t2), &overlap2);
    out.second_peak_ratio = out.correlation > 0 ? std::max(0.0, second) / out.correlation : 1.0;
  }
  const int match_cells = std::max(1, cv::countNonZero(m_valid));
  out.overlap_cells = overlap;
  out.overlap_fraction = static_cast<double>(overlap) / match_cells;
  // A floor that repeats itself within the patch aligns as well one period off (and the
  // second peak need not show it: the period's shift overlaps less).
  out.self_similarity = std::max(query.self_similarity, match.self_similarity);
  out.T_match_query = Eigen::Isometry3d::Identity();
  out.T_match_query.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  out.T_match_query.translation() = Eigen::Vector3d(t.x(), t.y(), 0.0);
  out.accepted = out.response >= o.min_response && out.second_peak_ratio <= o.max_second_peak_ratio &&
                 out.overlap_fraction >= o.min_overlap_fraction && out.correlation >= o.min_correlation &&
                 out.self_similarity <= o.max_self_similarity;
  return out;
}

}  // namespace slam::loop
