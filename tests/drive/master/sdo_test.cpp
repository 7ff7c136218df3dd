#include <gtest/gtest.h>

#include <string>

#include "drive/canopen_master.hpp"
#include "testing/fake_node.hpp"
#include "test_support.hpp"

namespace drive::canopen {
namespace {

using drive::testing::FakeNode;

class MasterTest : public ::testing::Test {
 protected:
  MasterTest() {
    MasterConfig c;
    c.node_ids = {3};
    c.sdo_timeout = std::chrono::milliseconds(100);
    c.heartbeat_consumer_time = std::chrono::milliseconds(100);
    c.clock = clock.clock();
    master = std::make_unique<Master>(*endpoint, c);
    EXPECT_FALSE(master->start());
  }
  drive::testing::FakeClock clock;
  VirtualBus bus{clock.clock()};
  std::unique_ptr<CanBus> endpoint = bus.open("master");
  FakeNode node{bus, 3};
  std::unique_ptr<Master> master;
};

TEST_F(MasterTest, ExpeditedDownloadAndUpload) {
  ASSERT_TRUE(master->write<std::uint16_t>(3, 0x1017, 0, 250).ok());
  EXPECT_EQ(node.get(0x1017, 0), (std::vector<std::uint8_t>{0xFA, 0x00}));
  std::uint32_t v = 0;
  ASSERT_TRUE(master->read(3, 0x1017, 0, 2, v).ok());
  EXPECT_EQ(v, 250u);
  node.set_u(0x2000, 1, 4, 0xDEADBEEF);
  ASSERT_TRUE(master->read(3, 0x2000, 1, 4, v).ok());
  EXPECT_EQ(v, 0xDEADBEEFu);
  const SdoResult wrong = master->read(3, 0x2000, 1, 2, v);
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.error->message.find("expected 2"), std::string::npos);
}

TEST_F(MasterTest, SegmentedDownloadAndUploadBothWays) {
  const std::string text = "robotd wheel drive, segmented SDO of 43 bytes";
  const std::vector<std::uint8_t> bytes(text.begin(), text.end());
  ASSERT_TRUE(master->download(3, 0x1008, 0, bytes).ok());
  EXPECT_EQ(node.get(0x1008, 0), bytes);
  node.set(0x1009, 0, std::vector<std::uint8_t>(bytes.rbegin(), bytes.rend()));
  const SdoResult r = master->upload(3, 0x1009, 0);
  ASSERT_TRUE(r.ok()) << r.error->message;
  EXPECT_EQ(r.data, std::vector<std::uint8_t>(bytes.rbegin(), bytes.rend()));
  // Exactly 7 and 14 bytes: the last segment is full.
  for (std::size_t n : {5u, 7u, 14u}) {
    std::vector<std::uint8_t> d(n, static_cast<std::uint8_t>(n));
    ASSERT_TRUE(master->download(3, 0x2001, 0, d).ok());
    const SdoResult back = master->upload(3, 0x2001, 0);
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(back.data, d);
  }
}

TEST_F(MasterTest, AbortCodeBecomesAReadableError) {
  node.abort_on(0x6060, 0, static_cast<std::uint32_t>(protocol::SdoAbort::kValueRange));
  const SdoResult r = master->write<std::int8_t>(3, 0x6060, 0, 42);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error->kind, SdoError::Kind::kAbort);
  EXPECT_EQ(r.error->abort_code, 0x06090030u);
  EXPECT_NE(r.error->message.find("Invalid value for parameter"), std::string::npos) << r.error->message;
  EXPECT_NE(r.error->message.find("0x6060:00"), std::string::npos) << r.error->message;
  const SdoResult missing = master->upload(3, 0x5555, 0);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error->abort_code, 0x06020000u);
  EXPECT_STREQ(sdo_abort_text(0x06020000), "Object does not exist in the object dictionary");
  EXPECT_STREQ(sdo_abort_text(0x05030000), "Toggle bit not alternated");
  EXPECT_STREQ(sdo_abort_text(0x12345678), "unknown abort code");
  EXPECT_EQ(master->counters().sdo_aborts, 2u);
}

TEST_F(MasterTest, TimeoutAbortsTheTransfer) {
  node.set_sdo_silent(true);
  const SdoResult r = master->write<std::uint16_t>(3, 0x1017, 0, 100);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error->kind, SdoError::Kind::kTimeout);
  EXPECT_EQ(r.error->abort_code, 0x05040000u);
  bus.flush();
  EXPECT_EQ(node.aborts_received(), 1);  // the master told the server
  EXPECT_EQ(master->counters().sdo_timeouts, 1u);
  node.set_sdo_silent(false);
  EXPECT_TRUE(master->write<std::uint16_t>(3, 0x1017, 0, 100).ok());  // the next transfer works
}

TEST_F(MasterTest, WrongToggleBitIsAborted) {
  node.set(0x1008, 0, std::vector<std::uint8_t>(20, 0x41));
  node.set_bad_upload_toggle(true);
  const SdoResult r = master->upload(3, 0x1008, 0);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error->kind, SdoError::Kind::kProtocol);
  EXPECT_EQ(r.error->abort_code, 0x05030000u);
  bus.flush();
  EXPECT_EQ(node.aborts_received(), 1);
}

TEST_F(MasterTest, PdoConfigurationFollowsCia301) {
  PdoConfig tpdo{2, protocol::kTpdo2Base, 1,
                 {protocol::mapping_entry(0x6064, 0, 32), protocol::mapping_entry(0x606C, 0, 32)}};
  ASSERT_TRUE(master->configure_pdo(3, true, tpdo).ok());
  const auto w = node.writes();
  ASSERT_EQ(w.size(), 7u);
  auto expect = [&](std::size_t i, std::uint16_t index, std::uint8_t sub, std::uint32_t value) {
    EXPECT_EQ(w[i].index, index) << i;
    EXPECT_EQ(w[i].sub, sub) << i;
    EXPECT_EQ(w[i].value(), value) << i;
  };
  expect(0, 0x1801, 1, 0x80000283);  // invalid first
  expect(1, 0x1A01, 0, 0);           // mapping count 0
  expect(2, 0x1A01, 1, 0x60640020);
  expect(3, 0x1A01, 2, 0x606C0020);
  expect(4, 0x1A01, 0, 2);           // count
  expect(5, 0x1801, 2, 1);           // every SYNC
  expect(6, 0x1801, 1, 0x283);       // valid again
  EXPECT_EQ(w[1].data.size(), 1u);   // sub 0 is a u8
  EXPECT_EQ(w[0].data.size(), 4u);
}

TEST_F(MasterTest, NmtBootUpHeartbeatLossAndUnknownIds) {
  std::vector<Master::NodeEvent> events;
  std::mutex m;
  // Handlers must be set before start(): make a second master on its own endpoint.
  auto ep = bus.open("master2");
  MasterConfig c;
  c.node_ids = {3};
  c.heartbeat_consumer_time = std::chrono::milliseconds(100);
  c.clock = clock.clock();
  Master m2(*ep, c);
  m2.set_handlers([&](std::uint8_t, Master::NodeEvent e, const NodeStatus&) {
    std::lock_guard<std::mutex> lock(m);
    events.push_back(e);
  }, nullptr, nullptr, nullptr);
  ASSERT_FALSE(m2.start());
  node.power_on();
  ASSERT_TRUE(m2.wait_seen(3, std::chrono::milliseconds(1000)));
  EXPECT_EQ(m2.node_status(3).boot_ups, 1u);
  EXPECT_EQ(m2.node_status(3).nmt, protocol::NmtState::kPreOperational);
  ASSERT_FALSE(m2.nmt(protocol::NmtCommand::kStart, 3));
  bus.flush();
  EXPECT_EQ(node.nmt(), protocol::NmtState::kOperational);
  ASSERT_FALSE(m2.send_sync());  // the fake answers with a heartbeat
  bus.flush();
  EXPECT_EQ(m2.node_status(3).nmt, protocol::NmtState::kOperational);
  clock.advance(0.05);
  EXPECT_TRUE(m2.check_heartbeats(clock.now()).empty());
  clock.advance(0.1);
  EXPECT_EQ(m2.check_heartbeats(clock.now()), std::vector<std::uint8_t>{3});
  EXPECT_TRUE(m2.node_status(3).lost);
  EXPECT_TRUE(m2.check_heartbeats(clock.now()).empty());  // reported once
  ASSERT_FALSE(m2.send_sync());
  bus.flush();
  EXPECT_FALSE(m2.node_status(3).lost);
  {
    std::lock_guard<std::mutex> lock(m);
    EXPECT_EQ(events, (std::vector<Master::NodeEvent>{Master::NodeEvent::kBootUp, Master::NodeEvent::kStateChanged,
                                                      Master::NodeEvent::kLost, Master::NodeEvent::kRecovered}));
  }
  endpoint->send(make_frame(0x123, {1, 2, 3}));
  endpoint->send(make_frame(0x703, {}));  // heartbeat without its state byte
  bus.flush();
  EXPECT_EQ(m2.counters().unknown_frames, 1u + 0u + 0u);
  EXPECT_EQ(m2.counters().malformed, 1u);
}

TEST(MasterConfigTest, RejectsBadNodeIds) {
  VirtualBus bus;
  auto ep = bus.open("m");
  MasterConfig c;
  c.node_ids = {0};
  EXPECT_THROW(Master(*ep, c), std::invalid_argument);
  c.node_ids = {128};
  EXPECT_THROW(Master(*ep, c), std::invalid_argument);
}

}  // namespace
}  // namespace drive::canopen
