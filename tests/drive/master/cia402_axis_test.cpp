#include "drive/cia402_axis.hpp"

#include <gtest/gtest.h>

namespace drive {
namespace {

using protocol::DriveState;
using protocol::encode_statusword;

TEST(Cia402AxisTest, WalksToOperationEnabled) {
  Cia402Axis a;
  a.set_goal(Cia402Axis::Goal::kEnabled);
  const api::Time t;
  a.on_statusword(encode_statusword(DriveState::kSwitchOnDisabled), 3, t);
  EXPECT_EQ(a.next_controlword(), 0x06);
  a.on_statusword(encode_statusword(DriveState::kReadyToSwitchOn), 3, t);
  EXPECT_EQ(a.next_controlword(), 0x07);
  a.on_statusword(encode_statusword(DriveState::kSwitchedOn) | 0x10, 3, t);
  EXPECT_EQ(a.next_controlword(), 0x0F);
  a.on_statusword(encode_statusword(DriveState::kOperationEnabled) | 0x10 | 0x400, 3, t);
  EXPECT_EQ(a.next_controlword(), 0x0F);
  EXPECT_TRUE(a.enabled());
  a.set_halt(true);
  EXPECT_EQ(a.next_controlword(), 0x10F);
  a.set_goal(Cia402Axis::Goal::kQuickStop);
  EXPECT_EQ(a.next_controlword(), 0x02);
  a.on_statusword(encode_statusword(DriveState::kQuickStopActive), 3, t);
  EXPECT_EQ(a.next_controlword(), 0x02);
  a.set_goal(Cia402Axis::Goal::kEnabled);  // out of quick stop through switch on disabled
  EXPECT_EQ(a.next_controlword(), 0x00);
}

TEST(Cia402AxisTest, FaultResetIsARisingEdgeWithBoundedRetries) {
  Cia402Config c;
  c.max_fault_resets = 2;
  c.fault_reset_wait_cycles = 3;
  Cia402Axis a(c);
  a.set_goal(Cia402Axis::Goal::kEnabled);
  a.on_statusword(encode_statusword(DriveState::kFault), 3, {});
  EXPECT_TRUE(a.faulted());
  EXPECT_EQ(a.next_controlword(), 0x00);  // no reset unless asked
  a.request_fault_reset();
  int edges = 0;
  std::uint16_t last = 0;
  for (int i = 0; i < 40; ++i) {
    const std::uint16_t cw = a.next_controlword();
    if ((cw & 0x80) && !(last & 0x80)) ++edges;
    last = cw;
  }
  EXPECT_EQ(edges, 2);
  EXPECT_TRUE(a.state().fault_reset_exhausted);
  a.request_fault_reset();
  EXPECT_EQ(a.next_controlword(), 0x00);
  EXPECT_EQ(a.next_controlword(), 0x80);
  a.on_statusword(encode_statusword(DriveState::kSwitchOnDisabled), 3, {});
  EXPECT_FALSE(a.faulted());
  EXPECT_EQ(a.next_controlword(), 0x06);
}

}  // namespace
}  // namespace drive
