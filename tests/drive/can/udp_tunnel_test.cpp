#include "drive/can/udp_tunnel.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cerrno>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "frame_collector.hpp"

extern char** environ;

namespace drive {
namespace {

using testing::FrameCollector;
using testing::same_frame;

/// A plain UDP socket on 127.0.0.1, free port: plays a misbehaving or hand-made peer.
class RawUdp {
 public:
  RawUdp() : fd_(::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0)) {
    if (fd_ < 0) throw std::runtime_error("socket");
    sockaddr_in a = loopback(0);
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) < 0) throw std::runtime_error("bind");
    socklen_t len = sizeof a;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
  }
  ~RawUdp() { ::close(fd_); }
  RawUdp(const RawUdp&) = delete;
  RawUdp& operator=(const RawUdp&) = delete;

  std::uint16_t port() const { return port_; }
  UdpEndpoint endpoint() const { return {"127.0.0.1", port_}; }
  void send_to(std::uint16_t port, const std::vector<std::uint8_t>& bytes) const {
    const sockaddr_in a = loopback(port);
    ASSERT_EQ(::sendto(fd_, bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&a), sizeof a),
              static_cast<ssize_t>(bytes.size()));
  }
  /// One datagram, or nullopt after a generous time-out.
  std::optional<std::vector<std::uint8_t>> receive() const {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, 30'000) != 1) return std::nullopt;
    std::vector<std::uint8_t> buf(65536);
    const ssize_t n = ::recv(fd_, buf.data(), buf.size(), 0);
    if (n < 0) return std::nullopt;
    buf.resize(static_cast<std::size_t>(n));
    return buf;
  }

 private:
  static sockaddr_in loopback(std::uint16_t port) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    return a;
  }
  int fd_;
  std::uint16_t port_ = 0;
};

std::vector<std::uint8_t> datagram(std::uint16_t seq, std::initializer_list<can_frame> frames) {
  const std::vector<can_frame> v(frames);
  return udp_tunnel::encode(seq, v);
}

/// A started tunnel on a free loopback port whose peer is `peer`.
std::unique_ptr<UdpTunnelBus> open_tunnel(FrameCollector& collector, UdpEndpoint peer = {}) {
  UdpTunnelOptions options;
  options.peer = peer;
  auto bus = std::make_unique<UdpTunnelBus>(options);
  collector.attach(*bus);
  const std::error_code ec = bus->start();
  EXPECT_FALSE(ec) << bus->last_error();
  return bus;
}

TEST(UdpEndpointTest, ParsesAndPrints) {
  const UdpEndpoint e = UdpEndpoint::parse("127.0.0.1:20000");
  EXPECT_EQ(e.address, "127.0.0.1");
  EXPECT_EQ(e.port, 20000);
  EXPECT_EQ(e.to_string(), "127.0.0.1:20000");
  EXPECT_THROW(UdpEndpoint::parse("127.0.0.1"), std::invalid_argument);
  EXPECT_THROW(UdpEndpoint::parse("localhost:1"), std::invalid_argument);
  EXPECT_THROW(UdpEndpoint::parse("127.0.0.1:70000"), std::invalid_argument);
  EXPECT_THROW(UdpEndpoint::parse("127.0.0.1:12x"), std::invalid_argument);
}

TEST(UdpTunnelCodecTest, EncodesTheDocumentedBytes) {
  can_frame rtr{};
  rtr.can_id = 0x701 | CAN_RTR_FLAG;
  rtr.can_dlc = 1;
  const std::vector<can_frame> frames = {make_frame(0x181, {0x27, 0x06, 0x03}), rtr};
  const std::vector<std::uint8_t> expected = {
      0xC5, 0x12, 0x34, 2,                                // magic, sequence 0x1234, 2 frames
      0x00, 0x00, 0x01, 0x81, 3, 0x27, 0x06, 0x03,        // id 0x181, dlc 3, data
      0x40, 0x00, 0x07, 0x01, 1,                          // RTR 0x701, dlc 1, no data
  };
  EXPECT_EQ(udp_tunnel::encode(0x1234, frames), expected);
  const auto d = udp_tunnel::decode(expected);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->sequence, 0x1234);
  ASSERT_EQ(d->frames.size(), 2u);
  EXPECT_TRUE(same_frame(d->frames[0], frames[0]));
  EXPECT_EQ(d->frames[1].can_id, rtr.can_id);
  EXPECT_EQ(d->frames[1].can_dlc, 1);
}

TEST(UdpTunnelCodecTest, RoundTripsExtendedAndEmptyFrames) {
  can_frame ext = make_frame(0, {1, 2, 3, 4, 5, 6, 7, 8});
  ext.can_id = 0x1ABCDEF0 | CAN_EFF_FLAG;
  const std::vector<can_frame> frames = {ext, make_frame(0x80, {}), make_frame(0x000, {0x01, 0x05})};
  const auto d = udp_tunnel::decode(udp_tunnel::encode(65535, frames));
  ASSERT_TRUE(d);
  EXPECT_EQ(d->sequence, 65535);
  ASSERT_EQ(d->frames.size(), frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) EXPECT_TRUE(same_frame(d->frames[i], frames[i])) << i;
  EXPECT_TRUE(udp_tunnel::decode(udp_tunnel::encode(7, {})));  // an empty datagram is valid
}

TEST(UdpTunnelCodecTest, RejectsMalformedDatagramsWithAReason) {
  std::string why;
  const std::vector<std::uint8_t> good = datagram(1, {make_frame(0x181, {1, 2, 3})});
  auto check = [&](std::vector<std::uint8_t> bytes, const std::string& expected) {
    why.clear();
    EXPECT_FALSE(udp_tunnel::decode(bytes, &why));
    EXPECT_NE(why.find(expected), std::string::npos) << why;
  };
  check({}, "truncated header");
  check({0xC5, 0, 1}, "truncated header");
  auto wrong_magic = good;
  wrong_magic[0] = 0x41;
  check(wrong_magic, "wrong magic 0x41");
  check(std::vector<std::uint8_t>(good.begin(), good.end() - 1), "truncated in frame 1 of 1");
  check(std::vector<std::uint8_t>(good.begin(), good.begin() + 6), "truncated in frame 1 of 1");
  auto big_dlc = good;
  big_dlc[8] = 9;
  check(big_dlc, "dlc 9 > 8");
  auto trailing = good;
  trailing.push_back(0);
  check(trailing, "1 bytes after the last frame");
  auto more_frames = good;
  more_frames[3] = 2;
  check(more_frames, "truncated in frame 2 of 2");
}

TEST(UdpTunnelTest, BindingPortZeroReportsTheBoundPort) {
  FrameCollector c;
  auto bus = open_tunnel(c);
  EXPECT_EQ(bus->local_endpoint().address, "127.0.0.1");
  EXPECT_NE(bus->local_endpoint().port, 0);
  EXPECT_NE(bus->name().find("udp:127.0.0.1:" + std::to_string(bus->local_endpoint().port)), std::string::npos);
}

TEST(UdpTunnelTest, SendWithoutPeerOrBeforeStartFails) {
  UdpTunnelBus stopped(UdpTunnelOptions{});
  EXPECT_EQ(stopped.send(make_frame(1, {})), std::errc::not_connected);
  FrameCollector c;
  auto bus = open_tunnel(c);  // peer port 0: nowhere to send
  EXPECT_EQ(bus->send(make_frame(1, {})), std::errc::not_connected);
  EXPECT_NE(bus->last_error().find("no peer"), std::string::npos) << bus->last_error();
  EXPECT_EQ(bus->stats().tx_errors, 1u);
}

TEST(UdpTunnelTest, FramesGoBothWaysInOrderBetweenTwoEndpoints) {
  FrameCollector at_a, at_b;
  auto a = open_tunnel(at_a);
  auto b = open_tunnel(at_b, a->local_endpoint());
  a->set_peer(b->local_endpoint());
  constexpr int kFrames = 200;
  for (int i = 0; i < kFrames; ++i) {
    const auto byte = static_cast<std::uint8_t>(i);
    ASSERT_FALSE(a->send(make_frame(0x200 + static_cast<std::uint32_t>(i % 64), {byte, 0xAA}))) << a->last_error();
    ASSERT_FALSE(b->send(make_frame(0x180, {byte}))) << b->last_error();
  }
  ASSERT_TRUE(at_b.wait_frames(kFrames));
  ASSERT_TRUE(at_a.wait_frames(kFrames));
  const auto got_b = at_b.frames(), got_a = at_a.frames();
  for (int i = 0; i < kFrames; ++i) {
    const auto byte = static_cast<std::uint8_t>(i);
    EXPECT_TRUE(same_frame(got_b[static_cast<std::size_t>(i)],
                           make_frame(0x200 + static_cast<std::uint32_t>(i % 64), {byte, 0xAA})))
        << i;
    EXPECT_TRUE(same_frame(got_a[static_cast<std::size_t>(i)], make_frame(0x180, {byte}))) << i;
  }
  EXPECT_EQ(a->stats().tx_frames, static_cast<std::uint64_t>(kFrames));
  EXPECT_EQ(a->stats().rx_frames, static_cast<std::uint64_t>(kFrames));
  EXPECT_EQ(b->stats().lost, 0u);
  EXPECT_EQ(b->stats().malformed, 0u);
  EXPECT_TRUE(at_a.events().empty());
}

TEST(UdpTunnelTest, SendBatchPacksFramesIntoFewDatagrams) {
  RawUdp peer;
  FrameCollector c;
  auto bus = open_tunnel(c, peer.endpoint());
  std::vector<can_frame> frames;
  for (std::uint32_t i = 0; i < kUdpTunnelMaxFramesPerDatagram + 5; ++i) {
    frames.push_back(make_frame(0x100 + i, {static_cast<std::uint8_t>(i)}));
  }
  ASSERT_FALSE(bus->send_batch(frames)) << bus->last_error();
  const auto first = peer.receive();
  const auto second = peer.receive();
  ASSERT_TRUE(first && second);
  const auto d1 = udp_tunnel::decode(*first), d2 = udp_tunnel::decode(*second);
  ASSERT_TRUE(d1 && d2);
  EXPECT_EQ(d1->frames.size(), kUdpTunnelMaxFramesPerDatagram);
  EXPECT_EQ(d2->frames.size(), 5u);
  EXPECT_EQ(static_cast<std::uint16_t>(d1->sequence + 1), d2->sequence);
  EXPECT_TRUE(same_frame(d1->frames[0], frames[0]));
  EXPECT_TRUE(same_frame(d2->frames[4], frames.back()));
}

TEST(UdpTunnelTest, ABatchedDatagramIsDeliveredFrameByFrameInOrder) {
  RawUdp peer;
  FrameCollector c;
  auto bus = open_tunnel(c, peer.endpoint());
  peer.send_to(bus->local_endpoint().port,
               datagram(40, {make_frame(0x701, {0x05}), make_frame(0x181, {0x27, 0x06}), make_frame(0x281, {})}));
  ASSERT_TRUE(c.wait_frames(3));
  const auto got = c.frames();
  EXPECT_EQ(got[0].can_id, 0x701u);
  EXPECT_EQ(got[1].can_id, 0x181u);
  EXPECT_EQ(got[2].can_id, 0x281u);
  EXPECT_EQ(bus->stats().rx_frames, 3u);
}

TEST(UdpTunnelTest, ASequenceGapIsReportedAsLostDatagrams) {
  RawUdp peer;
  FrameCollector c;
  auto bus = open_tunnel(c, peer.endpoint());
  const std::uint16_t port = bus->local_endpoint().port;
  // 65534, 65535, 0 wrap without a gap; then 1 and 2 never come.
  for (std::uint16_t seq : {65534, 65535, 0, 3, 4}) peer.send_to(port, datagram(seq, {make_frame(0x181, {})}));
  ASSERT_TRUE(c.wait_frames(5));
  const auto events = c.events();
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].kind, BusEvent::Kind::kDatagramLost);
  EXPECT_NE(events[0].detail.find("2 datagram(s) lost (sequence 1 to 2)"), std::string::npos) << events[0].detail;
  EXPECT_EQ(bus->stats().lost, 2u);
  EXPECT_EQ(bus->stats().rx_frames, 5u);
}

TEST(UdpTunnelTest, ALateDatagramIsDroppedAndAPeerRestartResynchronizes) {
  RawUdp peer;
  FrameCollector c;
  auto bus = open_tunnel(c, peer.endpoint());
  const std::uint16_t port = bus->local_endpoint().port;
  peer.send_to(port, datagram(1000, {make_frame(0x101, {})}));
  peer.send_to(port, datagram(1001, {make_frame(0x102, {})}));
  peer.send_to(port, datagram(1000, {make_frame(0x103, {})}));  // duplicate: late, dropped
  peer.send_to(port, datagram(0, {make_frame(0x104, {})}));     // far behind: the peer restarted
  peer.send_to(port, datagram(1, {make_frame(0x105, {})}));
  ASSERT_TRUE(c.wait_frames(4));
  const auto got = c.frames();
  ASSERT_EQ(got.size(), 4u);
  EXPECT_EQ(got[2].can_id, 0x104u);
  EXPECT_EQ(got[3].can_id, 0x105u);
  EXPECT_EQ(bus->stats().late, 1u);
  EXPECT_EQ(bus->stats().lost, 0u);
}

TEST(UdpTunnelTest, MalformedDatagramsAreDroppedCountedAndReported) {
  RawUdp peer;
  FrameCollector c;
  auto bus = open_tunnel(c, peer.endpoint());
  const std::uint16_t port = bus->local_endpoint().port;
  auto good = datagram(10, {make_frame(0x181, {1, 2, 3})});
  auto wrong_magic = good;
  wrong_magic[0] = 0x00;
  auto big_dlc = datagram(11, {make_frame(0x181, {1, 2, 3})});
  big_dlc[8] = 200;
  auto truncated = datagram(12, {make_frame(0x181, {1, 2, 3})});
  truncated.resize(truncated.size() - 2);
  peer.send_to(port, good);
  peer.send_to(port, wrong_magic);
  peer.send_to(port, big_dlc);
  peer.send_to(port, truncated);
  peer.send_to(port, {0xC5});
  peer.send_to(port, std::vector<std::uint8_t>(1000, 0xFF));
  peer.send_to(port, datagram(13, {make_frame(0x182, {4})}));
  ASSERT_TRUE(c.wait_frames(2));
  const auto got = c.frames();
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[1].can_id, 0x182u);
  const CanBusStats s = bus->stats();
  EXPECT_EQ(s.malformed, 5u);
  EXPECT_EQ(s.lost, 0u);  // the malformed ones with a readable header kept the sequence
  EXPECT_EQ(s.rx_frames, 2u);
  const auto events = c.events();
  ASSERT_EQ(events.size(), 5u);
  for (const BusEvent& e : events) EXPECT_EQ(e.kind, BusEvent::Kind::kMalformed) << e.detail;
  EXPECT_NE(events[0].detail.find("wrong magic"), std::string::npos) << events[0].detail;
  EXPECT_NE(events[1].detail.find("dlc 200 > 8"), std::string::npos) << events[1].detail;
  EXPECT_NE(events[2].detail.find("truncated"), std::string::npos) << events[2].detail;
}

TEST(UdpTunnelTest, ADatagramFromAStrangerIsDropped) {
  RawUdp peer, stranger;
  FrameCollector c;
  auto bus = open_tunnel(c, peer.endpoint());
  stranger.send_to(bus->local_endpoint().port, datagram(1, {make_frame(0x000, {0x01, 0x00})}));
  peer.send_to(bus->local_endpoint().port, datagram(1, {make_frame(0x181, {})}));
  ASSERT_TRUE(c.wait_frames(1));
  EXPECT_EQ(c.frames()[0].can_id, 0x181u);
  EXPECT_EQ(bus->stats().malformed, 1u);
  ASSERT_EQ(c.events().size(), 1u);
  EXPECT_NE(c.events()[0].detail.find("not the peer"), std::string::npos);
}

TEST(UdpTunnelTest, StopFromInsideAHandlerEndsDeliveryWithoutDeadlock) {
  FrameCollector at_a;
  auto a = open_tunnel(at_a);
  UdpTunnelOptions options;
  options.peer = a->local_endpoint();
  auto b = std::make_unique<UdpTunnelBus>(options);
  std::mutex m;
  std::condition_variable cv;
  int calls = 0;
  b->set_handlers(
      [&](const can_frame&, api::Time) {
        b->stop();
        std::lock_guard<std::mutex> lock(m);
        ++calls;
        cv.notify_all();
      },
      nullptr);
  ASSERT_FALSE(b->start());
  a->set_peer(b->local_endpoint());
  const std::vector<can_frame> batch = {make_frame(1, {}), make_frame(2, {}), make_frame(3, {})};
  ASSERT_FALSE(a->send_batch(batch));
  {
    std::unique_lock<std::mutex> lock(m);
    ASSERT_TRUE(cv.wait_for(lock, FrameCollector::kTimeout, [&] { return calls > 0; }));
  }
  b.reset();  // joins the receive thread
  EXPECT_EQ(calls, 1);  // the rest of the batch was not delivered after stop()
}

/// The echo node as a child process, its stdout on a pipe.
class EchoNode {
 public:
  explicit EchoNode(std::uint16_t peer_port) {
    int fds[2];
    if (::pipe2(fds, O_CLOEXEC) != 0) throw std::runtime_error("pipe");
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
    const std::string path = UDP_ECHO_NODE_PATH;
    const std::string port = std::to_string(peer_port);
    char* argv[] = {const_cast<char*>(path.c_str()), const_cast<char*>(port.c_str()), nullptr};
    const int rc = ::posix_spawn(&pid_, path.c_str(), &actions, nullptr, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    ::close(fds[1]);
    out_ = fds[0];
    if (rc != 0) {
      pid_ = -1;
      throw std::runtime_error("cannot spawn " + path + ": " + std::strerror(rc));
    }
  }
  ~EchoNode() {
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      wait();
    }
    ::close(out_);
  }
  EchoNode(const EchoNode&) = delete;
  EchoNode& operator=(const EchoNode&) = delete;

  /// The port it printed, 0 when it printed nothing in time.
  std::uint16_t read_port() {
    std::string line;
    while (line.find('\n') == std::string::npos) {
      pollfd p{out_, POLLIN, 0};
      if (::poll(&p, 1, 30'000) != 1) return 0;
      char buf[64];
      const ssize_t n = ::read(out_, buf, sizeof buf);
      if (n <= 0) return 0;
      line.append(buf, static_cast<std::size_t>(n));
    }
    unsigned port = 0;
    if (std::sscanf(line.c_str(), "port %u", &port) != 1) return 0;
    return static_cast<std::uint16_t>(port);
  }
  /// Waits for the child to exit; its exit status, or -1.
  int wait() {
    int status = 0;
    while (::waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
    }
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
  int out_ = -1;
};

TEST(UdpTunnelTest, TunnelToASeparateProcess) {
  FrameCollector c;
  auto bus = open_tunnel(c);
  EchoNode node(bus->local_endpoint().port);
  const std::uint16_t node_port = node.read_port();
  ASSERT_NE(node_port, 0) << "the echo node did not report its port";
  bus->set_peer(UdpEndpoint{"127.0.0.1", node_port});
  ASSERT_GT(node.pid(), 0);
  EXPECT_NE(node.pid(), ::getpid());

  constexpr std::uint32_t kFrames = 100;
  std::vector<can_frame> batch;
  for (std::uint32_t i = 0; i < kFrames; ++i) {
    const can_frame f = make_frame(0x200 + i, {static_cast<std::uint8_t>(i), 0x11, 0x22});
    if (i % 2 == 0) {
      ASSERT_FALSE(bus->send(f)) << bus->last_error();
    } else {
      batch.assign(1, f);
      ASSERT_FALSE(bus->send_batch(batch)) << bus->last_error();
    }
  }
  ASSERT_TRUE(c.wait_frames(kFrames));
  const auto got = c.frames();
  for (std::uint32_t i = 0; i < kFrames; ++i) {
    EXPECT_TRUE(same_frame(got[i], make_frame(0x201 + i, {static_cast<std::uint8_t>(i), 0x11, 0x22}))) << i;
  }
  ASSERT_FALSE(bus->send(make_frame(0x7FF, {})));  // tells the node to finish
  ASSERT_TRUE(c.wait_frames(kFrames + 1));
  EXPECT_EQ(node.wait(), 0);
  EXPECT_EQ(bus->stats().lost, 0u);
  EXPECT_EQ(bus->stats().malformed, 0u);
}

}  // namespace
}  // namespace drive
