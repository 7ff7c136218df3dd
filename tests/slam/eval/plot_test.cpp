#include "slam/eval/plot.hpp"

#include <gtest/gtest.h>

#include <sstream>

#include "eval_test_util.hpp"
#include "slam/eval/error.hpp"

namespace slam::eval {
namespace {

using testing::helix;
using testing::moved;
using testing::pose_at;
using testing::some_rigid_transform;
using testing::xml_problem;

/// The points of the polyline with this class, in pixels. (String search, not std::regex, whose
/// recursive matcher overflows the stack on long attributes.)
std::vector<Eigen::Vector2d> polyline(const std::string& svg, const std::string& cls) {
  const std::size_t tag = svg.find("<polyline class=\"" + cls + "\"");
  if (tag == std::string::npos) return {};
  const std::size_t begin = svg.find(" points=\"", tag);
  if (begin == std::string::npos || begin > svg.find('>', tag)) return {};
  const std::size_t first = begin + 9;
  std::istringstream in(svg.substr(first, svg.find('"', first) - first));
  std::vector<Eigen::Vector2d> out;
  std::string pair;
  while (in >> pair) {
    const auto comma = pair.find(',');
    out.emplace_back(std::stod(pair.substr(0, comma)), std::stod(pair.substr(comma + 1)));
  }
  return out;
}

TEST(PlotTest, SvgIsWellFormedWithBothTrajectoriesErrorsAndLegend) {
  const auto gt = helix(300);
  auto est = gt;
  for (std::size_t i = 0; i < est.size(); ++i) est[i].p.y() += 0.05 * std::sin(0.1 * i);
  est = moved(est, some_rigid_transform());
  const AteResult ate = evaluate_ate(gt, est);
  PlotOptions o;
  o.groundtruth_label = "gt <&> \"1\".txt";
  o.estimate_label = "est.txt";
  const std::string svg = render_trajectory_svg(gt, est, ate, o);
  EXPECT_EQ(xml_problem(svg), "");
  EXPECT_NE(svg.find("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"900\" height=\"700\""),
            std::string::npos);
  EXPECT_EQ(polyline(svg, "groundtruth").size() > 10, true);
  EXPECT_EQ(polyline(svg, "estimate").size() > 10, true);
  EXPECT_NE(svg.find("<path class=\"errors\""), std::string::npos);
  EXPECT_NE(svg.find("class=\"legend\""), std::string::npos);
  EXPECT_NE(svg.find("class=\"scale-bar\""), std::string::npos);
  EXPECT_NE(svg.find("class=\"start\""), std::string::npos);
  EXPECT_NE(svg.find("class=\"end\""), std::string::npos);
  EXPECT_NE(svg.find("gt &lt;&amp;&gt; &quot;1&quot;.txt"), std::string::npos);  // escaped
  char rmse[32];
  std::snprintf(rmse, sizeof rmse, "ATE RMSE %.4f m", ate.error_m.rmse);
  EXPECT_NE(svg.find(rmse), std::string::npos) << rmse;
}

TEST(PlotTest, BothAxesShareOneScale) {
  // A 4 m x 1 m rectangle: its drawn width must be exactly 4 times its drawn height.
  std::vector<api::StampedPose> gt;
  const Eigen::Vector3d corners[] = {{0, 0, 0}, {4, 0, 0}, {4, 1, 0}, {0, 1, 0}, {0, 0.01, 0}};
  for (int i = 0; i < 5; ++i) gt.push_back(pose_at(i, corners[i]));
  const AteResult ate = evaluate_ate(gt, gt);
  const auto pts = polyline(render_trajectory_svg(gt, gt, ate), "groundtruth");
  ASSERT_EQ(pts.size(), 5u);
  const double w = pts[1].x() - pts[0].x();
  const double h = pts[1].y() - pts[2].y();  // y grows downwards in SVG
  EXPECT_GT(w, 400.0);
  EXPECT_NEAR(w / h, 4.0, 0.01);
}

TEST(PlotTest, PlaneOptionSelectsTheProjectedAxes) {
  // A path in x-z only: drawn flat in the x-y view, as a figure in the x-z view.
  std::vector<api::StampedPose> gt;
  for (int i = 0; i < 50; ++i)
    gt.push_back(pose_at(0.1 * i, {std::cos(0.2 * i), 0, std::sin(0.2 * i)}));
  const AteResult ate = evaluate_ate(gt, gt);
  EXPECT_EQ(dominant_plane(gt), PlotPlane::kXZ);
  auto height = [](const std::vector<Eigen::Vector2d>& pts) {
    double lo = 1e9, hi = -1e9;
    for (const auto& p : pts) lo = std::min(lo, p.y()), hi = std::max(hi, p.y());
    return hi - lo;
  };
  PlotOptions o;
  EXPECT_LT(height(polyline(render_trajectory_svg(gt, gt, ate, o), "groundtruth")), 1.0);
  o.plane = PlotPlane::kXZ;
  const std::string svg = render_trajectory_svg(gt, gt, ate, o);
  EXPECT_GT(height(polyline(svg, "groundtruth")), 300.0);
  EXPECT_NE(svg.find(">z [m]</text>"), std::string::npos);
}

TEST(PlotTest, DominantPlaneDropsTheAxisOfLeastVariance) {
  std::vector<api::StampedPose> yz;
  for (int i = 0; i < 20; ++i) yz.push_back(pose_at(i, {0.01 * (i % 2), i * 0.1, -0.2 * i}));
  EXPECT_EQ(dominant_plane(yz), PlotPlane::kYZ);
  EXPECT_EQ(dominant_plane(helix(200)), PlotPlane::kXY);
  EXPECT_EQ(dominant_plane({}), PlotPlane::kXY);
}

TEST(PlotTest, UnwritablePathIsAnError) {
  const auto gt = helix(20);
  const AteResult ate = evaluate_ate(gt, gt);
  EXPECT_THROW(write_trajectory_svg("/nonexistent-dir/plot.svg", gt, gt, ate), EvalError);
}

}  // namespace
}  // namespace slam::eval
