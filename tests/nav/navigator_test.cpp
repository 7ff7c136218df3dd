#include <gtest/gtest.h>

#include <cmath>

#include "nav/navigator.hpp"
#include "synthetic_depth.hpp"

namespace nav {
namespace {

using testing::Box;

NavigatorOptions small() {
  NavigatorOptions o;
  o.grid.origin_xy_m = {-1.0, -3.0};
  o.grid.width_cells = 120;  // x in [-1, 5]
  o.grid.height_cells = 120; // y in [-3, 3]
  o.grid.pixel_stride = 1;
  return o;
}

api::Time at(double s) { return api::Time::from_seconds(1.0 + s); }

Eigen::Isometry3d body(double x, double y, double yaw) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, 0.0);
  return T;
}

// Looks around from (0, 0) at the boxes, several frames per heading.
void look_around(Navigator& nav, const std::vector<Box>& boxes, double t0) {
  const auto K = testing::small_camera();
  int k = 0;
  for (double yaw = -1.2; yaw <= 1.2 + 1e-9; yaw += 0.3) {
    const auto T = testing::camera_pose(0.0, 0.0, yaw);
    const api::Image d = testing::render_depth(K, T, boxes);
    for (int i = 0; i < 3; ++i) {
      const auto s = nav.update_depth(at(t0 + 0.1 * k++), d, K, T);
      ASSERT_FALSE(s.rejected) << s.reason;
    }
  }
}

TEST(Navigator, RejectsBadGoalsWithAReason) {
  auto nav = create_navigator(small());
  auto r = nav->set_goal({2.0, 0.0, std::nullopt});
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(r.reason.find("not tracking"), std::string::npos) << r.reason;

  nav->update_pose(at(0), body(0, 0, 0), false);
  r = nav->set_goal({2.0, 0.0, std::nullopt});
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(r.reason.find("not tracking"), std::string::npos) << r.reason;

  nav->update_pose(at(0), body(0, 0, 0), true);
  r = nav->set_goal({std::nan(""), 0.0, std::nullopt});
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(r.reason.find("non-finite"), std::string::npos);
  r = nav->set_goal({1.0, 1.0, std::numeric_limits<double>::infinity()});
  EXPECT_FALSE(r.accepted);
  r = nav->set_goal({50.0, 0.0, std::nullopt});
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(r.reason.find("outside the map"), std::string::npos) << r.reason;

  look_around(*nav, {Box{{2.0, -0.3, 0.0}, {2.4, 0.3, 0.5}}}, 0.0);
  r = nav->set_goal({2.05, 0.0, std::nullopt});
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(r.reason.find("inside an obstacle"), std::string::npos) << r.reason;
  EXPECT_EQ(nav->status().goal_id, 0u);  // nothing was accepted

  // A camera frame without depth is rejected with a reason, not integrated.
  api::ImageFrame no_depth;
  no_depth.t = at(4);
  const GridUpdateStats rej = nav->update_frame(no_depth, testing::small_camera(), testing::camera_pose(0, 0, 0));
  EXPECT_TRUE(rej.rejected);
  EXPECT_STRNE(rej.reason, "");

  const StepResult idle = nav->step(at(5));
  EXPECT_FALSE(idle.drive);
  EXPECT_EQ(idle.v_mps, 0.0);
}

TEST(Navigator, LifecycleAcceptedActiveSucceededPreemptedCanceled) {
  auto nav = create_navigator(small());
  nav->update_pose(at(0), body(0, 0, 0), true);
  const auto g1 = nav->set_goal({3.0, 0.0, std::nullopt});
  ASSERT_TRUE(g1.accepted) << g1.reason;
  EXPECT_EQ(nav->status().state, api::GoalStatus::kAccepted);
  StepResult r = nav->step(at(0.1));
  EXPECT_TRUE(r.drive);
  EXPECT_TRUE(r.replanned);
  EXPECT_EQ(r.status.state, api::GoalStatus::kActive);
  EXPECT_NEAR(r.status.distance_remaining_m, 3.0, 0.05);
  EXPECT_TRUE(std::isfinite(r.status.eta_s));
  EXPECT_GT(r.status.eta_s, 0.0);
  EXPECT_GT(r.v_mps, 0.0);  // it starts moving
  EXPECT_FALSE(nav->planned_path().empty());

  // A new goal preempts the first.
  const auto g2 = nav->set_goal({3.0, 1.0, std::nullopt});
  ASSERT_TRUE(g2.accepted);
  EXPECT_EQ(g2.preempted_goal_id, g1.goal_id);
  EXPECT_GT(g2.goal_id, g1.goal_id);
  r = nav->step(at(0.2));
  EXPECT_EQ(r.status.goal_id, g2.goal_id);
  EXPECT_EQ(r.status.state, api::GoalStatus::kActive);

  // At the goal: succeeded, and the navigator stops suggesting.
  nav->update_pose(at(0.3), body(3.0, 1.05, 0.0), true);
  r = nav->step(at(0.3));
  EXPECT_EQ(r.status.state, api::GoalStatus::kSucceeded);
  EXPECT_FALSE(r.drive);
  EXPECT_DOUBLE_EQ(r.status.distance_remaining_m, 0.0);

  // Cancel.
  const auto g3 = nav->set_goal({0.0, 0.0, std::nullopt});
  ASSERT_TRUE(g3.accepted);
  EXPECT_EQ(g3.preempted_goal_id, 0u);  // the previous one had finished
  nav->step(at(0.4));
  nav->cancel("operator");
  EXPECT_EQ(nav->status().state, api::GoalStatus::kCanceled);
  EXPECT_EQ(nav->status().reason, "operator");
  r = nav->step(at(0.5));
  EXPECT_FALSE(r.drive);
  EXPECT_TRUE(nav->planned_path().empty());
}

TEST(Navigator, FinalHeadingIsReachedByTurningInPlace) {
  auto nav = create_navigator(small());
  nav->update_pose(at(0), body(1.0, 0.0, 0.0), true);
  ASSERT_TRUE(nav->set_goal({1.0, 0.05, M_PI / 2}).accepted);
  StepResult r = nav->step(at(0.1));
  EXPECT_TRUE(r.drive);
  EXPECT_EQ(r.v_mps, 0.0);
  EXPECT_GT(r.omega_radps, 0.0);  // counter-clockwise toward +pi/2
  nav->update_pose(at(0.2), body(1.0, 0.0, M_PI / 2 - 0.05), true);
  r = nav->step(at(0.2));
  EXPECT_EQ(r.status.state, api::GoalStatus::kSucceeded);
}

TEST(Navigator, TrackingLostStopsAtOnceAndAbortsAfterTheTimeout) {
  auto nav = create_navigator(small());
  nav->update_pose(at(0), body(0, 0, 0), true);
  ASSERT_TRUE(nav->set_goal({3.0, 0.0, std::nullopt}).accepted);
  StepResult r = nav->step(at(0.1));
  ASSERT_GT(r.v_mps, 0.0);
  nav->update_pose(at(0.2), body(0.05, 0, 0), false);
  r = nav->step(at(0.2));
  EXPECT_TRUE(r.drive);
  EXPECT_EQ(r.v_mps, 0.0);
  EXPECT_EQ(r.omega_radps, 0.0);
  EXPECT_EQ(r.status.state, api::GoalStatus::kActive);
  for (double t = 0.3; t < 1.15; t += 0.1) {
    nav->update_pose(at(t), body(0.05, 0, 0), false);
    r = nav->step(at(t));
    EXPECT_EQ(r.v_mps, 0.0);
  }
  nav->update_pose(at(1.4), body(0.05, 0, 0), false);
  r = nav->step(at(1.4));
  EXPECT_EQ(r.status.state, api::GoalStatus::kAborted);
  EXPECT_EQ(r.status.reason, "tracking lost");
  EXPECT_FALSE(r.drive);
  // A stale pose (none for longer than the pose timeout) stops the robot as well.
  nav->update_pose(at(2.0), body(0.05, 0, 0), true);
  ASSERT_TRUE(nav->set_goal({3.0, 0.0, std::nullopt}).accepted);
  r = nav->step(at(2.1));
  EXPECT_GT(r.v_mps, 0.0);
  r = nav->step(at(3.0));
  EXPECT_EQ(r.v_mps, 0.0);
}

TEST(Navigator, GoalBehindAWallAcrossTheMapIsAbortedAsUnreachable) {
  auto nav = create_navigator(small());
  nav->update_pose(at(0), body(0, 0, 0), true);
  look_around(*nav, {Box{{3.0, -3.5, 0.0}, {3.2, 3.5, 1.0}}}, 0.0);
  const auto g = nav->set_goal({4.0, 0.0, std::nullopt});
  ASSERT_TRUE(g.accepted) << g.reason;  // not inside the wall
  nav->update_pose(at(3.0), body(0, 0, 0), true);
  const StepResult r = nav->step(at(3.0));
  EXPECT_EQ(r.status.state, api::GoalStatus::kAborted);
  EXPECT_EQ(r.status.reason.rfind("unreachable", 0), 0u) << r.status.reason;
  EXPECT_FALSE(r.drive);
  EXPECT_EQ(r.v_mps, 0.0);
}

TEST(Navigator, ALoopCorrectionMovesTheGridAndThePathIsPlannedAgain) {
  // A wall across x = 2 with a gap at y in [-0.6, 0.6]; the goal beyond it. Then a loop
  // correction shifts the world by 0.6 m in y: the gap is now at y in [0, 1.2] and the path
  // planned after the correction runs through the moved gap, not through the old one (which is
  // wall after the shift).
  auto nav = create_navigator(small());
  nav->update_pose(at(0), body(0, 0, 0), true);
  const std::vector<Box> wall = {Box{{2.0, -3.5, 0.0}, {2.2, -0.6, 1.0}}, Box{{2.0, 0.6, 0.0}, {2.2, 3.5, 1.0}}};
  look_around(*nav, wall, 0.0);
  ASSERT_TRUE(nav->set_goal({4.0, 0.6, std::nullopt}).accepted);
  nav->update_pose(at(3.0), body(0, 0, 0), true);
  StepResult r = nav->step(at(3.0));
  ASSERT_TRUE(r.replanned);
  const auto crossing_y = [](const std::vector<Eigen::Vector2d>& path) {
    for (std::size_t i = 1; i < path.size(); ++i) {
      if (path[i - 1].x() < 2.1 && path[i].x() >= 2.1) return 0.5 * (path[i - 1].y() + path[i].y());
    }
    return std::nan("");
  };
  const double before = crossing_y(nav->planned_path());
  ASSERT_LT(std::abs(before), 0.3) << "the first path crosses x = 2.1 at y " << before << " (" << nav->planned_path().size()
                                   << " points, " << r.status.reason << ")";

  Eigen::Isometry3d T_new_old = Eigen::Isometry3d::Identity();
  T_new_old.translation() = Eigen::Vector3d(0.0, 0.6, 0.0);
  ASSERT_TRUE(nav->apply_correction(T_new_old));
  EXPECT_TRUE(nav->planned_path().empty());  // dropped until the next step plans again
  nav->update_pose(at(3.1), T_new_old * body(0, 0, 0), true);  // the corrected pose
  r = nav->step(at(3.1));
  EXPECT_TRUE(r.replanned);
  const double after = crossing_y(nav->planned_path());
  EXPECT_GT(after, 0.3) << "the path after the correction crosses x = 2.1 at y " << after;
  EXPECT_LT(after, 0.9);
  EXPECT_GT(after - before, 0.3);
  // A non-finite correction changes nothing.
  Eigen::Isometry3d bad = Eigen::Isometry3d::Identity();
  bad.translation().x() = std::nan("");
  EXPECT_FALSE(nav->apply_correction(bad));
  EXPECT_FALSE(nav->planned_path().empty());
}

TEST(Navigator, GridSnapshotShowsWhatWasSeen) {
  auto nav = create_navigator(small());
  EXPECT_EQ(nav->grid_snapshot().width, 0);  // nothing seen yet
  nav->update_pose(at(0), body(0, 0, 0), true);
  look_around(*nav, {Box{{2.0, -0.3, 0.0}, {2.4, 0.3, 0.5}}}, 0.0);
  const GridSnapshot s = nav->grid_snapshot();
  ASSERT_GT(s.width, 0);
  ASSERT_EQ(s.cells.size(), static_cast<std::size_t>(s.width * s.height));
  int occ = 0, free = 0, unknown = 0;
  for (auto c : s.cells) {
    if (c < 0) ++unknown;
    else if (c > 50) ++occ;
    else ++free;
  }
  EXPECT_GT(occ, 5);
  EXPECT_GT(free, 100);
  EXPECT_GT(unknown, 0);
  EXPECT_GT(s.version, 0u);
  EXPECT_DOUBLE_EQ(s.resolution_m, 0.05);
}

}  // namespace
}  // namespace nav
