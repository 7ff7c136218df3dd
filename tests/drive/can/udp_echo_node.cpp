// The far end of the two-process UDP tunnel test: binds 127.0.0.1 on a free port, prints
// "port <n>" on stdout, and answers every frame from the peer with the same data under id + 1.
// A frame with id 0x7FF makes it answer 0x7FF and exit 0; so does 60 s without a frame, or the
// death of its parent (PR_SET_PDEATHSIG), so a failed test never leaves it behind.
//
//   drive_can_udp_echo_node <peer port>

#include <sys/prctl.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <string>

#include "drive/can/udp_tunnel.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s <peer port>\n", argv[0]);
    return 2;
  }
  ::prctl(PR_SET_PDEATHSIG, SIGTERM);
  drive::UdpTunnelOptions options;
  options.peer = drive::UdpEndpoint{"127.0.0.1", static_cast<std::uint16_t>(std::atoi(argv[1]))};
  drive::UdpTunnelBus bus(options);

  std::mutex mutex;
  std::condition_variable changed;
  bool quit = false;
  std::uint64_t frames = 0;
  bus.set_handlers(
      [&](const can_frame& frame, api::Time) {
        can_frame answer = frame;
        const bool last = (frame.can_id & CAN_SFF_MASK) == 0x7FF;
        if (!last) answer.can_id = (frame.can_id & CAN_SFF_MASK) + 1;
        if (auto ec = bus.send(answer)) std::fprintf(stderr, "echo node: %s\n", bus.last_error().c_str());
        std::lock_guard<std::mutex> lock(mutex);
        ++frames;
        quit = quit || last;
        changed.notify_all();
      },
      [](const drive::BusEvent& e) { std::fprintf(stderr, "echo node: event: %s\n", e.detail.c_str()); });
  if (auto ec = bus.start()) {
    std::fprintf(stderr, "echo node: %s\n", bus.last_error().c_str());
    return 1;
  }
  std::printf("port %u\n", static_cast<unsigned>(bus.local_endpoint().port));
  std::fflush(stdout);

  std::unique_lock<std::mutex> lock(mutex);
  while (!quit) {
    const std::uint64_t before = frames;
    if (!changed.wait_for(lock, std::chrono::seconds(60), [&] { return quit || frames != before; })) {
      std::fprintf(stderr, "echo node: 60 s without a frame, exiting\n");
      break;
    }
  }
  lock.unlock();
  bus.stop();
  return quit ? 0 : 1;
}
