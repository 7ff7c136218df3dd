#include "drive/can/socketcan_bus.hpp"

#include <gtest/gtest.h>

#include "frame_collector.hpp"

namespace drive {
namespace {

using testing::FrameCollector;
using testing::same_frame;

#define SKIP_WITHOUT_VCAN0()                                                  \
  do {                                                                        \
    if (!SocketCanBus::interface_exists("vcan0")) {                           \
      GTEST_SKIP() << "no vcan0 on this machine: SocketCAN test skipped";     \
    }                                                                         \
  } while (false)

std::unique_ptr<SocketCanBus> open_vcan0(FrameCollector& collector, SocketCanOptions options = {}) {
  options.interface = "vcan0";
  auto bus = std::make_unique<SocketCanBus>(options);
  collector.attach(*bus);
  const std::error_code ec = bus->start();
  EXPECT_FALSE(ec) << bus->last_error();
  return bus;
}

TEST(SocketCanBusTest, AMissingInterfaceGivesAClearError) {
  if (SocketCanBus::interface_exists("can7")) GTEST_SKIP() << "this machine has a can7";
  SocketCanOptions options;
  options.interface = "can7";
  SocketCanBus bus(options);
  EXPECT_EQ(bus.start(), std::errc::no_such_device);
  EXPECT_EQ(bus.last_error(), "CAN interface 'can7' not found (ip link show can7)");
  EXPECT_EQ(bus.send(make_frame(0x181, {})), std::errc::not_connected);
  EXPECT_EQ(bus.stats().tx_errors, 1u);
  EXPECT_EQ(bus.name(), "can7");
  bus.stop();  // harmless when never started
}

TEST(SocketCanBusTest, AnOverlongInterfaceNameIsRejected) {
  SocketCanOptions options;
  options.interface = "a_name_longer_than_ifnamsiz";
  SocketCanBus bus(options);
  EXPECT_EQ(bus.start(), std::errc::invalid_argument);
  EXPECT_NE(bus.last_error().find("longer than 15"), std::string::npos) << bus.last_error();
}

TEST(SocketCanBusTest, DecodesErrorFramesIntoEvents) {
  can_frame f{};
  f.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  f.can_dlc = CAN_ERR_DLC;
  EXPECT_EQ(decode_error_frame(f, {}).kind, BusEvent::Kind::kBusOff);
  f.can_id = CAN_ERR_FLAG | CAN_ERR_RESTARTED;
  EXPECT_EQ(decode_error_frame(f, {}).kind, BusEvent::Kind::kRestarted);
  EXPECT_EQ(decode_error_frame(f, {}).detail, "controller restarted");

  f.can_id = CAN_ERR_FLAG | CAN_ERR_CRTL | CAN_ERR_CNT;
  f.data[1] = CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE;
  f.data[6] = 130;
  f.data[7] = 0;
  const BusEvent e = decode_error_frame(f, api::Time::from_ns(42));
  EXPECT_EQ(e.kind, BusEvent::Kind::kErrorFrame);
  EXPECT_EQ(e.detail, "controller: rx-passive tx-passive; tx/rx error counters 130/0");
  EXPECT_EQ(e.t, api::Time::from_ns(42));

  can_frame p{};
  p.can_id = CAN_ERR_FLAG | CAN_ERR_PROT | CAN_ERR_ACK | CAN_ERR_LOSTARB | CAN_ERR_TRX;
  p.can_dlc = CAN_ERR_DLC;
  p.data[0] = 5;
  p.data[2] = CAN_ERR_PROT_STUFF | CAN_ERR_PROT_TX;
  p.data[3] = CAN_ERR_PROT_LOC_ACK;
  p.data[4] = CAN_ERR_TRX_CANL_SHORT_TO_GND;
  EXPECT_EQ(decode_error_frame(p, {}).detail,
            "lost arbitration at bit 5; protocol: stuff on-transmission at ack-slot; transceiver: "
            "CANL-short-to-gnd; no ack on transmission (is anyone else on the bus? termination?)");
}

TEST(SocketCanBusTest, Vcan0FramesFromAnotherSocketArriveInOrder) {
  SKIP_WITHOUT_VCAN0();
  FrameCollector at_a, at_b;
  auto a = open_vcan0(at_a);
  auto b = open_vcan0(at_b);
  for (std::uint8_t i = 0; i < 20; ++i) ASSERT_FALSE(a->send(make_frame(0x181, {i, 0x06}))) << a->last_error();
  ASSERT_TRUE(at_b.wait_frames(20));
  const auto got = at_b.frames();
  for (std::uint8_t i = 0; i < 20; ++i) EXPECT_TRUE(same_frame(got[i], make_frame(0x181, {i, 0x06})));
  EXPECT_TRUE(at_a.frames().empty());  // receive_own_messages is off by default
  EXPECT_EQ(a->stats().tx_frames, 20u);
  EXPECT_EQ(b->stats().rx_frames, 20u);
}

TEST(SocketCanBusTest, Vcan0FiltersAndOwnMessages) {
  SKIP_WITHOUT_VCAN0();
  FrameCollector at_a, at_b;
  SocketCanOptions own;
  own.receive_own_messages = true;
  auto a = open_vcan0(at_a, own);
  SocketCanOptions filtered;
  filtered.filters = {{0x180, 0x780}};  // TPDO1 of every node: 0x180..0x1FF
  auto b = open_vcan0(at_b, filtered);
  ASSERT_FALSE(a->send(make_frame(0x701, {0x05})));
  ASSERT_FALSE(a->send(make_frame(0x182, {0x27})));
  ASSERT_TRUE(at_b.wait_frames(1));
  ASSERT_TRUE(at_a.wait_frames(2));
  EXPECT_EQ(at_b.frames()[0].can_id, 0x182u);
  EXPECT_EQ(at_a.frames()[0].can_id, 0x701u);
}

}  // namespace
}  // namespace drive
