// drive_sim as a separate process on the far end of a UDP tunnel: the daemon's view of it.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "drive/can/udp_tunnel.hpp"
#include "drive/protocol.hpp"

namespace drive {
namespace {

namespace p = drive::protocol;

/// drive_sim with pipes on its stdin and stdout.
class Child {
 public:
  explicit Child(std::vector<std::string> args) {
    int in[2], out[2];
    if (::pipe(in) != 0 || ::pipe(out) != 0) return;
    pid_ = ::fork();
    if (pid_ == 0) {
      ::dup2(in[0], STDIN_FILENO);
      ::dup2(out[1], STDOUT_FILENO);
      ::close(in[1]);
      ::close(out[0]);
      std::vector<char*> argv;
      argv.push_back(const_cast<char*>(DRIVE_SIM_PATH));
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(DRIVE_SIM_PATH, argv.data());
      ::_exit(127);
    }
    ::close(in[0]);
    ::close(out[1]);
    stdin_ = in[1];
    stdout_ = ::fdopen(out[0], "r");
  }
  ~Child() {
    if (pid_ <= 0) return;
    const std::string quit = "quit\n";
    if (::write(stdin_, quit.data(), quit.size()) < 0) ::kill(pid_, SIGTERM);
    int status = 0;
    for (int i = 0; i < 100 && ::waitpid(pid_, &status, WNOHANG) == 0; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      if (i == 99) {
        ::kill(pid_, SIGKILL);
        ::waitpid(pid_, &status, 0);
      }
    }
    ::close(stdin_);
    if (stdout_) std::fclose(stdout_);
  }
  /// One line of its stdout (blocks until there is one or it exits).
  std::string line() {
    char buf[256];
    if (!stdout_ || !std::fgets(buf, sizeof buf, stdout_)) return {};
    return buf;
  }
  bool started() const { return pid_ > 0; }

 private:
  pid_t pid_ = -1;
  int stdin_ = -1;
  FILE* stdout_ = nullptr;
};

TEST(DriveSimProcessTest, AnswersSdoNmtAndSyncOverTheUdpTunnel) {
  UdpTunnelOptions o;
  o.bind = UdpEndpoint::parse("127.0.0.1:0");
  o.peer = UdpEndpoint::parse("127.0.0.1:0");
  UdpTunnelBus bus(o);
  std::mutex m;
  std::condition_variable cv;
  std::vector<can_frame> rx;
  bus.set_handlers(
      [&](const can_frame& f, api::Time) {
        std::lock_guard<std::mutex> lock(m);
        rx.push_back(f);
        cv.notify_all();
      },
      nullptr);
  ASSERT_FALSE(bus.start()) << bus.last_error();
  const std::string self = bus.local_endpoint().to_string();

  Child child({"--bind", "127.0.0.1:0", "--peer", self, "--node", "3", "--project-pdos", "--status-s", "0"});
  ASSERT_TRUE(child.started());
  const std::string ready = child.line();
  const std::string prefix = "drive_sim: ready on ";
  ASSERT_EQ(ready.rfind(prefix, 0), 0u) << "drive_sim said: '" << ready << "'";
  std::string where = ready.substr(prefix.size());
  while (!where.empty() && (where.back() == '\n' || where.back() == '\r')) where.pop_back();
  bus.set_peer(UdpEndpoint::parse(where));

  // Sends `request` until a frame with `id` matching `ok` arrives (UDP may lose one).
  auto exchange = [&](const can_frame& request, std::uint32_t id, auto ok) {
    for (int attempt = 0; attempt < 50; ++attempt) {
      bus.send(request);
      std::unique_lock<std::mutex> lock(m);
      const bool got = cv.wait_for(lock, std::chrono::milliseconds(200), [&] {
        for (const auto& f : rx) {
          if (f.can_id == id && ok(f)) return true;
        }
        return false;
      });
      if (got) return true;
    }
    return false;
  };
  EXPECT_TRUE(exchange(make_frame(p::kSdoRxBase + 3, {0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0}), p::kSdoTxBase + 3,
                       [](const can_frame& f) {
                         return f.data[0] == 0x43 && f.data[4] == 0x92 && f.data[5] == 0x01 && f.data[6] == 0x02;
                       }));
  EXPECT_TRUE(exchange(make_frame(p::kNmt, {static_cast<std::uint8_t>(p::NmtCommand::kStart), 3}),
                       p::kHeartbeatBase + 3, [](const can_frame& f) { return f.can_dlc == 1 && f.data[0] == 0x05; }));
  EXPECT_TRUE(exchange(make_frame(p::kSync, {}), p::kTpdo1Base + 3,
                       [](const can_frame& f) { return f.can_dlc == p::kTpdo1Length; }));
  bus.stop();
}

}  // namespace
}  // namespace drive
