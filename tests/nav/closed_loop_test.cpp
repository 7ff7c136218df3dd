#include <gtest/gtest.h>

#include "nav/sim/closed_loop.hpp"

namespace nav {
namespace {

// The integration test of issue 10: the simulated robot drives down the road of dyn_person
// while the person walks across its lane just ahead of it (start delay 0: the person crosses
// the lane when the robot is ~1 m short of the crossing), and must reach the goal beyond.
TEST(ClosedLoop, ReachesAGoalAroundACrossingPersonWithoutCollision) {
  ClosedLoopOptions o;
  o.scenario = "dyn_person";
  o.seed = 3;
  o.start_delay_s = 0.0;
  o.goals = {{20.0, -1.0, std::nullopt}};
  o.render_width = 160;
  o.render_height = 120;
  const ClosedLoopResult r = run_closed_loop(o);
  ASSERT_EQ(r.goals.size(), 1u);
  EXPECT_TRUE(r.reached) << r.goals[0].reason;
  EXPECT_FALSE(r.collided) << "first overlap at " << r.first_collision_s << " s";
  EXPECT_GT(r.min_clearance_m, 0.0);
  // The person did come close: the robot had to deal with them.
  EXPECT_LT(r.min_dynamic_clearance_m, 2.0);
  EXPECT_GT(r.frames, 100);
  EXPECT_GT(r.time_s, 20.0 / 0.8 - 1.0);  // not faster than the speed limit allows
}

}  // namespace
}  // namespace nav
