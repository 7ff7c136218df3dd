#pragma once
// Shared by the daemon tests: teleop held for a while, as the dashboard's WASD keys send it.

#include <chrono>
#include <thread>

#include "server/daemon/daemon.hpp"

namespace server::daemon::test {

/// Sends teleop (v, omega) at 10 Hz for `duration`.
inline void drive_for(Daemon& d, double v_mps, double omega_radps, std::chrono::milliseconds duration) {
  const auto end = std::chrono::steady_clock::now() + duration;
  while (std::chrono::steady_clock::now() < end) {
    d.arbiter().teleop(api::TeleopCommand{v_mps, omega_radps});
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
}

}  // namespace server::daemon::test
