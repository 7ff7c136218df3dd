#include "sim/render/preview.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace sim::render {

MapView MapView::fit(const Eigen::AlignedBox2d& area, double px_per_m, double margin_m) {
  if (area.isEmpty() || !(px_per_m > 0.0)) {
    throw std::invalid_argument("MapView::fit: empty area or non-positive scale");
  }
  MapView v;
  v.px_per_m = px_per_m;
  v.min_xy = area.min() - Eigen::Vector2d::Constant(margin_m);
  const Eigen::Vector2d size = area.sizes() + Eigen::Vector2d::Constant(2 * margin_m);
  v.width = static_cast<int>(std::ceil(size.x() * px_per_m));
  v.height = static_cast<int>(std::ceil(size.y() * px_per_m));
  return v;
}

api::Image top_down_map(const Scene& scene, api::Time t, const MapView& view) {
  if (view.width <= 0 || view.height <= 0 || view.width > 8192 || view.height > 8192) {
    throw std::invalid_argument("top_down_map: view must be 1..8192 px on each side");
  }
  cv::Mat img(view.height, view.width, CV_8UC3, cv::Scalar(40, 40, 40));  // RGB order
  auto poly = [&](const auto& points) {
    std::vector<cv::Point> pts;
    for (const Eigen::Vector2d& p : points) {
      const Eigen::Vector2d px = view.to_pixel(p);
      pts.emplace_back(static_cast<int>(std::lround(px.x())), static_cast<int>(std::lround(px.y())));
    }
    return pts;
  };
  // Ground surfaces, lowest first, in their texture's mean colour.
  std::vector<Face> faces;
  scene.collect_faces(t, faces);
  std::vector<const Face*> ground;
  for (const Face& f : faces) {
    if (f.kind == SurfaceKind::kGround && std::abs(f.normal().z()) > 0.2) ground.push_back(&f);
  }
  std::stable_sort(ground.begin(), ground.end(), [](const Face* a, const Face* b) {
    return a->vertices[0].z() < b->vertices[0].z();
  });
  for (const Face* f : ground) {
    std::vector<Eigen::Vector2d> pts;
    for (int i = 0; i < f->vertex_count; ++i) pts.push_back(f->vertices[i].head<2>());
    const Eigen::Vector3f c = scene.texture(f->texture).mean_rgb().cwiseProduct(f->tint);
    cv::fillConvexPoly(img, poly(pts), cv::Scalar(std::min(255.f, c.x()), std::min(255.f, c.y()), std::min(255.f, c.z())));
  }
  // Obstacles: static dark grey, dynamic red, with outlines.
  for (const Footprint& fp : scene.footprints_at(t)) {
    const auto pts = poly(fp.polygon);
    const cv::Scalar fill = fp.dynamic ? cv::Scalar(220, 40, 40) : cv::Scalar(75, 75, 80);
    cv::fillConvexPoly(img, pts, fill);
    cv::polylines(img, std::vector<std::vector<cv::Point>>{pts}, true, cv::Scalar(15, 15, 15), 1);
  }
  api::Image out;
  out.width = view.width;
  out.height = view.height;
  out.format = api::PixelFormat::kRgb8;
  out.step = static_cast<std::size_t>(view.width) * 3;
  out.data = std::make_shared<std::vector<std::uint8_t>>(img.data, img.data + img.total() * 3);
  return out;
}

}  // namespace sim::render
