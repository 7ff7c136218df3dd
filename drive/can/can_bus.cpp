#include "drive/can/can_bus.hpp"

#include <algorithm>
#include <cstdio>
#include <ctime>

namespace drive {

api::Time steady_now() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return api::Time::from_ns(static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec);
}

can_frame make_frame(std::uint32_t id, std::initializer_list<std::uint8_t> data) {
  can_frame f{};
  f.can_id = id & CAN_SFF_MASK;
  f.can_dlc = static_cast<std::uint8_t>(std::min<std::size_t>(data.size(), CAN_MAX_DLEN));
  std::copy_n(data.begin(), f.can_dlc, f.data);
  return f;
}

std::string to_string(const can_frame& frame) {
  char buf[64];
  int n = std::snprintf(buf, sizeof buf, "0x%03X [%u]", frame.can_id & CAN_EFF_MASK,
                        static_cast<unsigned>(frame.can_dlc));
  for (int i = 0; i < frame.can_dlc && i < CAN_MAX_DLEN; ++i) {
    n += std::snprintf(buf + n, sizeof buf - static_cast<std::size_t>(n), " %02X", frame.data[i]);
  }
  return buf;
}

}  // namespace drive
