#include "drive/can/candump_log.hpp"

#include <gtest/gtest.h>
#include <linux/can/error.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "frame_collector.hpp"

namespace drive {
namespace {

using testing::same_frame;

api::Time at(const char* seconds) { return api::Time::parse_seconds(seconds); }

TEST(CandumpLogTest, WritesTheExactCandumpLine) {
  EXPECT_EQ(format_candump_line({at("1700000000.123456"), "can0", make_frame(0x181, {0x27, 0x06, 0x03})}),
            "(1700000000.123456) can0 181#270603");
}

TEST(CandumpLogTest, WritesExtendedRemoteEmptyAndErrorFrames) {
  can_frame ext = make_frame(0, {0xDE, 0xAD, 0xBE, 0xEF});
  ext.can_id = 0x1ABCDEF0 | CAN_EFF_FLAG;
  can_frame rtr{};
  rtr.can_id = 0x701 | CAN_RTR_FLAG;
  can_frame rtr3 = rtr;
  rtr3.can_dlc = 3;
  can_frame err{};
  err.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  err.can_dlc = CAN_ERR_DLC;
  const api::Time t = at("12.000001");
  EXPECT_EQ(format_candump_line({t, "can0", ext}), "(0000000012.000001) can0 1ABCDEF0#DEADBEEF");
  EXPECT_EQ(format_candump_line({t, "can0", rtr}), "(0000000012.000001) can0 701#R");
  EXPECT_EQ(format_candump_line({t, "can0", rtr3}), "(0000000012.000001) can0 701#R3");
  EXPECT_EQ(format_candump_line({t, "vcan1", make_frame(0x080, {})}), "(0000000012.000001) vcan1 080#");
  EXPECT_EQ(format_candump_line({t, "can0", err}), "(0000000012.000001) can0 20000040#0000000000000000");
}

TEST(CandumpLogTest, TruncatesStampsToMicroseconds) {
  EXPECT_EQ(format_candump_line({api::Time::from_ns(1'999'999'999), "can0", make_frame(1, {})}),
            "(0000000001.999999) can0 001#");
}

TEST(CandumpLogTest, ParsesWhatItWrites) {
  can_frame ext = make_frame(0, {1, 2, 3, 4, 5, 6, 7, 8});
  ext.can_id = 0x00000123 | CAN_EFF_FLAG;  // a small extended id keeps its 8 digits
  can_frame rtr{};
  rtr.can_id = 0x0701 | CAN_RTR_FLAG;
  rtr.can_dlc = 8;
  can_frame err{};
  err.can_id = CAN_ERR_FLAG | CAN_ERR_CRTL;
  err.can_dlc = CAN_ERR_DLC;
  err.data[1] = 0x30;
  const std::vector<CandumpRecord> records = {
      {at("1700000000.123456"), "can0", make_frame(0x181, {0x27, 0x06, 0x03})},
      {at("1700000000.223456"), "can0", ext},
      {at("1700000000.323456"), "can1", rtr},
      {at("1700000000.423456"), "vcan0", make_frame(0x000, {})},
      {at("1700000000.523456"), "can0", err},
  };
  std::stringstream log_text;
  {
    CandumpLog log(log_text);
    for (const auto& r : records) log.write(r);
    EXPECT_EQ(log.lines(), records.size());
  }
  const auto back = read_candump(log_text);
  ASSERT_EQ(back.size(), records.size());
  for (std::size_t i = 0; i < records.size(); ++i) {
    EXPECT_EQ(back[i].t, records[i].t) << i;
    EXPECT_EQ(back[i].interface, records[i].interface) << i;
    EXPECT_TRUE(same_frame(back[i].frame, records[i].frame)) << i << ": " << format_candump_line(back[i]);
  }
}

TEST(CandumpLogTest, ParsesCanUtilsVariants) {
  const CandumpRecord r = parse_candump_line("(1700000000.000001)  can0  1a2#de.ad.be.ef\r");
  EXPECT_EQ(r.frame.can_id, 0x1A2u);
  EXPECT_EQ(r.frame.can_dlc, 4);
  EXPECT_EQ(r.frame.data[3], 0xEF);
  const CandumpRecord rtr = parse_candump_line("(1.5) can0 12345678#R5");
  EXPECT_EQ(rtr.frame.can_id, 0x12345678u | CAN_EFF_FLAG | CAN_RTR_FLAG);
  EXPECT_EQ(rtr.frame.can_dlc, 5);
  EXPECT_EQ(rtr.t, api::Time::from_ns(1'500'000'000));
}

TEST(CandumpLogTest, RejectsBadLinesSayingWhy) {
  auto why = [](const char* line) {
    try {
      parse_candump_line(line);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(why("can0 181#00").find("expected '('"), std::string::npos);
  EXPECT_NE(why("(x.1) can0 181#00").find("not decimal seconds"), std::string::npos);
  EXPECT_NE(why("(1.0) can0 181").find("without '#'"), std::string::npos);
  EXPECT_NE(why("(1.0) can0 18#00").find("not 3 or 8 hex digits"), std::string::npos);
  EXPECT_NE(why("(1.0) can0 800#00").find("above 7FF"), std::string::npos);
  EXPECT_NE(why("(1.0) can0 181#0").find("odd number"), std::string::npos);
  EXPECT_NE(why("(1.0) can0 181#001122334455667788").find("more than 8"), std::string::npos);
  EXPECT_NE(why("(1.0) can0 181#zz").find("not hex"), std::string::npos);
  EXPECT_NE(why("(1.0) can0 181##0112233").find("CAN FD"), std::string::npos);
  EXPECT_NE(why("(1.0) can0 181#R9").find("not 0..8"), std::string::npos);

  std::stringstream text("(1.0) can0 181#00\n\n(2.0) can0 181#0\n");
  try {
    read_candump(text, "drive.log");
    FAIL() << "accepted a bad line";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("drive.log:3:"), std::string::npos) << e.what();
  }
}

TEST(CandumpLogTest, FileRoundTrip) {
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("drive_can_test_" + std::to_string(::getpid()) + ".log");
  {
    CandumpLog log(path.string());
    log.write(at("5.000100"), "can0", make_frame(0x000, {0x01, 0x00}));
    log.write(at("5.010000"), "can0", make_frame(0x080, {}));
  }
  const auto back = read_candump_file(path.string());
  std::filesystem::remove(path);
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(format_candump_line(back[0]), "(0000000005.000100) can0 000#0100");
  EXPECT_EQ(format_candump_line(back[1]), "(0000000005.010000) can0 080#");
  EXPECT_THROW(read_candump_file((path.parent_path() / "no" / "such.log").string()), std::runtime_error);
  EXPECT_THROW(CandumpLog((path.parent_path() / "no" / "such.log").string()), std::runtime_error);
}

}  // namespace
}  // namespace drive
