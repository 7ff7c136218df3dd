#include "drive/can/udp_tunnel.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/uio.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <mutex>
#include <stdexcept>

#include "internal/poll_thread.hpp"

namespace drive {

// ---- endpoint ----------------------------------------------------------------------------------

std::string UdpEndpoint::to_string() const { return address + ":" + std::to_string(port); }

UdpEndpoint UdpEndpoint::parse(const std::string& text) {
  const auto colon = text.rfind(':');
  const auto bad = [&] {
    return std::invalid_argument("UDP endpoint '" + text + "' is not address:port (e.g. 127.0.0.1:20000)");
  };
  if (colon == std::string::npos || colon == 0 || colon + 1 == text.size()) throw bad();
  UdpEndpoint e;
  e.address = text.substr(0, colon);
  in_addr probe{};
  if (::inet_pton(AF_INET, e.address.c_str(), &probe) != 1) throw bad();
  unsigned port = 0;
  const char* first = text.data() + colon + 1;
  const char* last = text.data() + text.size();
  const auto [end, ec] = std::from_chars(first, last, port);
  if (ec != std::errc() || end != last || port > 65535) throw bad();
  e.port = static_cast<std::uint16_t>(port);
  return e;
}

namespace {

bool to_sockaddr(const UdpEndpoint& e, sockaddr_in& out) {
  out = sockaddr_in{};
  out.sin_family = AF_INET;
  out.sin_port = htons(e.port);
  return ::inet_pton(AF_INET, e.address.c_str(), &out.sin_addr) == 1;
}

UdpEndpoint from_sockaddr(const sockaddr_in& in) {
  char buf[INET_ADDRSTRLEN] = {};
  ::inet_ntop(AF_INET, &in.sin_addr, buf, sizeof buf);
  return UdpEndpoint{buf, ntohs(in.sin_port)};
}

}  // namespace

// ---- codec -------------------------------------------------------------------------------------

namespace udp_tunnel {

std::vector<std::uint8_t> encode(std::uint16_t sequence, std::span<const can_frame> frames) {
  if (frames.size() > 255) {
    throw std::invalid_argument("UDP tunnel datagram of " + std::to_string(frames.size()) +
                                " frames: at most 255");
  }
  std::vector<std::uint8_t> out;
  out.reserve(kUdpTunnelHeaderBytes + frames.size() * (5 + CAN_MAX_DLEN));
  out.push_back(kUdpTunnelMagic);
  out.push_back(static_cast<std::uint8_t>(sequence >> 8));
  out.push_back(static_cast<std::uint8_t>(sequence & 0xFF));
  out.push_back(static_cast<std::uint8_t>(frames.size()));
  for (const can_frame& f : frames) {
    for (int shift = 24; shift >= 0; shift -= 8) out.push_back(static_cast<std::uint8_t>(f.can_id >> shift));
    const std::uint8_t dlc = std::min<std::uint8_t>(f.can_dlc, CAN_MAX_DLEN);
    out.push_back(dlc);
    if (!(f.can_id & CAN_RTR_FLAG)) out.insert(out.end(), f.data, f.data + dlc);
  }
  return out;
}

std::optional<Datagram> decode(std::span<const std::uint8_t> bytes, std::string* error) {
  const auto fail = [&](std::string why) -> std::optional<Datagram> {
    if (error) *error = std::move(why);
    return std::nullopt;
  };
  if (bytes.size() < kUdpTunnelHeaderBytes) {
    return fail("truncated header (" + std::to_string(bytes.size()) + " bytes)");
  }
  if (bytes[0] != kUdpTunnelMagic) {
    char buf[48];
    std::snprintf(buf, sizeof buf, "wrong magic 0x%02X (expected 0x%02X)", bytes[0], kUdpTunnelMagic);
    return fail(buf);
  }
  Datagram d;
  d.sequence = static_cast<std::uint16_t>((bytes[1] << 8) | bytes[2]);
  const std::size_t count = bytes[3];
  d.frames.reserve(count);
  std::size_t at = kUdpTunnelHeaderBytes;
  for (std::size_t i = 0; i < count; ++i) {
    const std::string which = std::to_string(i + 1) + " of " + std::to_string(count);
    if (bytes.size() - at < 5) return fail("truncated in frame " + which);
    can_frame f{};
    f.can_id = (std::uint32_t{bytes[at]} << 24) | (std::uint32_t{bytes[at + 1]} << 16) |
               (std::uint32_t{bytes[at + 2]} << 8) | std::uint32_t{bytes[at + 3]};
    f.can_dlc = bytes[at + 4];
    at += 5;
    if (f.can_dlc > CAN_MAX_DLEN) return fail("dlc " + std::to_string(f.can_dlc) + " > 8 in frame " + which);
    if (!(f.can_id & CAN_RTR_FLAG)) {
      if (bytes.size() - at < f.can_dlc) return fail("truncated in frame " + which);
      std::copy_n(bytes.begin() + static_cast<std::ptrdiff_t>(at), f.can_dlc, f.data);
      at += f.can_dlc;
    }
    d.frames.push_back(f);
  }
  if (at != bytes.size()) return fail(std::to_string(bytes.size() - at) + " bytes after the last frame");
  return d;
}

}  // namespace udp_tunnel

// ---- bus ---------------------------------------------------------------------------------------

struct UdpTunnelBus::State {
  explicit State(UdpTunnelOptions o) : options(std::move(o)), peer(options.peer), local(options.bind) {}

  void on_readable();
  void on_datagram(std::span<const std::uint8_t> bytes, const sockaddr_in& from, api::Time t);
  /// Sequence check; false when the datagram is to be dropped as late.
  bool check_sequence(std::uint16_t seq, api::Time t);
  void emit(BusEvent::Kind kind, std::string detail, api::Time t) {
    if (on_event) on_event(BusEvent{kind, std::move(detail), t});
  }
  std::error_code send_datagram(std::span<const can_frame> frames);
  std::string name_locked() const { return "udp:" + local.to_string() + ">" + peer.to_string(); }

  const UdpTunnelOptions options;
  FrameHandler on_frame;
  EventHandler on_event;
  internal::PollThread thread;

  mutable std::mutex mutex;  // guards everything below
  internal::Fd socket;
  UdpEndpoint peer;
  UdpEndpoint local;
  CanBusStats stats;
  std::string error;
  std::uint16_t tx_sequence = 0;
  // Receive-thread only.
  bool rx_synced = false;
  std::uint16_t rx_expected = 0;
  std::vector<std::uint8_t> buffer = std::vector<std::uint8_t>(65536);
};

bool UdpTunnelBus::State::check_sequence(std::uint16_t seq, api::Time t) {
  if (!rx_synced) {
    rx_synced = true;
    rx_expected = static_cast<std::uint16_t>(seq + 1);
    return true;
  }
  const std::uint16_t ahead = static_cast<std::uint16_t>(seq - rx_expected);
  if (ahead == 0) {
    rx_expected = static_cast<std::uint16_t>(seq + 1);
    return true;
  }
  const std::uint16_t behind = static_cast<std::uint16_t>(rx_expected - seq);
  if (behind <= 256) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      ++stats.late;
    }
    emit(BusEvent::Kind::kDatagramLost,
         "late datagram " + std::to_string(seq) + " dropped (expected " + std::to_string(rx_expected) + ")", t);
    return false;
  }
  if (ahead < 32768) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      stats.lost += ahead;
    }
    emit(BusEvent::Kind::kDatagramLost,
         std::to_string(ahead) + " datagram(s) lost (sequence " + std::to_string(rx_expected) + " to " +
             std::to_string(static_cast<std::uint16_t>(seq - 1)) + ")",
         t);
  }
  // else far behind: the peer restarted; resynchronize.
  rx_expected = static_cast<std::uint16_t>(seq + 1);
  return true;
}

void UdpTunnelBus::State::on_datagram(std::span<const std::uint8_t> bytes, const sockaddr_in& from,
                                      api::Time t) {
  const UdpEndpoint source = from_sockaddr(from);
  bool foreign = false;
  {
    std::lock_guard<std::mutex> lock(mutex);
    foreign = !(source == peer);
    if (foreign) ++stats.malformed;
  }
  if (foreign) {
    emit(BusEvent::Kind::kMalformed, "datagram from " + source.to_string() + " (not the peer) dropped", t);
    return;
  }
  std::string why;
  auto datagram = udp_tunnel::decode(bytes, &why);
  if (!datagram) {
    const bool header_ok = bytes.size() >= kUdpTunnelHeaderBytes && bytes[0] == kUdpTunnelMagic;
    if (header_ok) check_sequence(static_cast<std::uint16_t>((bytes[1] << 8) | bytes[2]), t);
    {
      std::lock_guard<std::mutex> lock(mutex);
      ++stats.malformed;
    }
    emit(BusEvent::Kind::kMalformed,
         "malformed datagram of " + std::to_string(bytes.size()) + " bytes from " + source.to_string() +
             " dropped: " + why,
         t);
    return;
  }
  if (!check_sequence(datagram->sequence, t)) return;
  {
    std::lock_guard<std::mutex> lock(mutex);
    stats.rx_frames += datagram->frames.size();
  }
  if (on_frame) {
    for (const can_frame& f : datagram->frames) {
      if (thread.stopping()) return;
      on_frame(f, t);
    }
  }
}

void UdpTunnelBus::State::on_readable() {
  while (!thread.stopping()) {
    sockaddr_in from{};
    iovec iov{buffer.data(), buffer.size()};
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec)) + 64];
    msghdr msg{};
    msg.msg_name = &from;
    msg.msg_namelen = sizeof from;
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    const ssize_t n = ::recvmsg(socket.get(), &msg, MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK) return;
      if (errno == EINTR) continue;
      const std::error_code ec = internal::last_errno();
      {
        std::lock_guard<std::mutex> lock(mutex);
        ++stats.rx_errors;
      }
      emit(BusEvent::Kind::kIoError, "udp receive: " + ec.message(), options.clock());
      return;
    }
    const api::Time t = internal::rx_time(msg, options.clock);
    if (msg.msg_flags & MSG_TRUNC) {
      {
        std::lock_guard<std::mutex> lock(mutex);
        ++stats.malformed;
      }
      emit(BusEvent::Kind::kMalformed, "oversized datagram dropped", t);
      continue;
    }
    on_datagram(std::span<const std::uint8_t>(buffer.data(), static_cast<std::size_t>(n)), from, t);
  }
}

std::error_code UdpTunnelBus::State::send_datagram(std::span<const can_frame> frames) {
  std::lock_guard<std::mutex> lock(mutex);
  std::error_code ec;
  sockaddr_in to{};
  if (!socket.valid()) {
    ec = std::make_error_code(std::errc::not_connected);
    error = name_locked() + ": send before start()";
  } else if (peer.port == 0 || !to_sockaddr(peer, to)) {
    ec = std::make_error_code(std::errc::not_connected);
    error = name_locked() + ": no peer to send to";
  } else {
    const std::vector<std::uint8_t> bytes = udp_tunnel::encode(tx_sequence, frames);
    const ssize_t n = ::sendto(socket.get(), bytes.data(), bytes.size(), MSG_DONTWAIT,
                               reinterpret_cast<const sockaddr*>(&to), sizeof to);
    if (n == static_cast<ssize_t>(bytes.size())) {
      ++tx_sequence;
      stats.tx_frames += frames.size();
      return {};
    }
    ec = n < 0 ? internal::last_errno() : std::make_error_code(std::errc::message_size);
    error = name_locked() + ": send: " + ec.message();
  }
  stats.tx_errors += 1;
  return ec;
}

UdpTunnelBus::UdpTunnelBus(UdpTunnelOptions options) : state_(std::make_unique<State>(std::move(options))) {}

UdpTunnelBus::~UdpTunnelBus() { stop(); }

void UdpTunnelBus::set_handlers(FrameHandler on_frame, EventHandler on_event) {
  state_->on_frame = std::move(on_frame);
  state_->on_event = std::move(on_event);
}

std::error_code UdpTunnelBus::start() {
  State& s = *state_;
  std::lock_guard<std::mutex> lock(s.mutex);
  if (s.socket.valid()) return {};
  sockaddr_in addr{};
  if (!to_sockaddr(s.options.bind, addr)) {
    s.error = "UDP tunnel bind address '" + s.options.bind.address + "' is not an IPv4 address";
    return std::make_error_code(std::errc::invalid_argument);
  }
  internal::Fd fd(::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
  if (!fd.valid()) {
    const std::error_code ec = internal::last_errno();
    s.error = "UDP tunnel socket: " + ec.message();
    return ec;
  }
  // A few hundred frames of slack either way at 1 kHz bursts.
  const int buffer_bytes = 1 << 20;
  ::setsockopt(fd.get(), SOL_SOCKET, SO_RCVBUF, &buffer_bytes, sizeof buffer_bytes);
  ::setsockopt(fd.get(), SOL_SOCKET, SO_SNDBUF, &buffer_bytes, sizeof buffer_bytes);
  if (auto ec = internal::enable_rx_timestamps(fd.get())) {
    s.error = "UDP tunnel: enabling receive timestamps: " + ec.message();
    return ec;
  }
  if (::bind(fd.get(), reinterpret_cast<const sockaddr*>(&addr), sizeof addr) < 0) {
    const std::error_code ec = internal::last_errno();
    s.error = "UDP tunnel: binding " + s.options.bind.to_string() + ": " + ec.message();
    return ec;
  }
  sockaddr_in bound{};
  socklen_t len = sizeof bound;
  ::getsockname(fd.get(), reinterpret_cast<sockaddr*>(&bound), &len);
  s.local = from_sockaddr(bound);
  s.socket = std::move(fd);
  s.rx_synced = false;
  const std::error_code ec = s.thread.start(
      s.socket.get(), [&s] { s.on_readable(); },
      [&s](std::error_code e) {
        {
          std::lock_guard<std::mutex> l(s.mutex);
          ++s.stats.rx_errors;
        }
        s.emit(BusEvent::Kind::kIoError, "udp poll: " + e.message(), s.options.clock());
      });
  if (ec) {
    s.error = "UDP tunnel: starting the receive thread: " + ec.message();
    s.socket.reset();
    return ec;
  }
  s.error.clear();
  return {};
}

void UdpTunnelBus::stop() {
  State& s = *state_;
  if (s.thread.on_this_thread()) {
    s.thread.stop();  // only asks; the socket closes on a stop() from another thread
    return;
  }
  s.thread.stop();
  std::lock_guard<std::mutex> lock(s.mutex);
  s.socket.reset();
}

std::error_code UdpTunnelBus::send(const can_frame& frame) {
  return state_->send_datagram(std::span<const can_frame>(&frame, 1));
}

std::error_code UdpTunnelBus::send_batch(std::span<const can_frame> frames) {
  while (!frames.empty()) {
    const std::size_t n = std::min(frames.size(), kUdpTunnelMaxFramesPerDatagram);
    if (auto ec = state_->send_datagram(frames.first(n))) return ec;
    frames = frames.subspan(n);
  }
  return {};
}

CanBusStats UdpTunnelBus::stats() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  return state_->stats;
}

std::string UdpTunnelBus::name() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  return state_->name_locked();
}

std::string UdpTunnelBus::last_error() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  return state_->error;
}

UdpEndpoint UdpTunnelBus::local_endpoint() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  return state_->local;
}

void UdpTunnelBus::set_peer(const UdpEndpoint& peer) {
  std::lock_guard<std::mutex> lock(state_->mutex);
  state_->peer = peer;
}

}  // namespace drive
