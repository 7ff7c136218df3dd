#include "drive/can/socketcan_bus.hpp"

#include <fcntl.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "internal/poll_thread.hpp"

namespace drive {

namespace {

void append(std::string& out, const char* text) {
  if (!out.empty() && out.back() != ' ') out += ' ';
  out += text;
}

void append_class(std::string& detail, const std::string& part) {
  if (!detail.empty()) detail += "; ";
  detail += part;
}

std::string controller_detail(std::uint8_t d) {
  std::string s = "controller:";
  if (d == CAN_ERR_CRTL_UNSPEC) append(s, "unspecified");
  if (d & CAN_ERR_CRTL_RX_OVERFLOW) append(s, "rx-overflow");
  if (d & CAN_ERR_CRTL_TX_OVERFLOW) append(s, "tx-overflow");
  if (d & CAN_ERR_CRTL_RX_WARNING) append(s, "rx-warning");
  if (d & CAN_ERR_CRTL_TX_WARNING) append(s, "tx-warning");
  if (d & CAN_ERR_CRTL_RX_PASSIVE) append(s, "rx-passive");
  if (d & CAN_ERR_CRTL_TX_PASSIVE) append(s, "tx-passive");
  if (d & CAN_ERR_CRTL_ACTIVE) append(s, "back-to-error-active");
  return s;
}

const char* protocol_location(std::uint8_t loc) {
  switch (loc) {
    case CAN_ERR_PROT_LOC_SOF: return "start-of-frame";
    case CAN_ERR_PROT_LOC_ID28_21: return "id-28-21";
    case CAN_ERR_PROT_LOC_ID20_18: return "id-20-18";
    case CAN_ERR_PROT_LOC_SRTR: return "srtr";
    case CAN_ERR_PROT_LOC_IDE: return "ide";
    case CAN_ERR_PROT_LOC_ID17_13: return "id-17-13";
    case CAN_ERR_PROT_LOC_ID12_05: return "id-12-05";
    case CAN_ERR_PROT_LOC_ID04_00: return "id-04-00";
    case CAN_ERR_PROT_LOC_RTR: return "rtr";
    case CAN_ERR_PROT_LOC_RES1: return "reserved-1";
    case CAN_ERR_PROT_LOC_RES0: return "reserved-0";
    case CAN_ERR_PROT_LOC_DLC: return "dlc";
    case CAN_ERR_PROT_LOC_DATA: return "data";
    case CAN_ERR_PROT_LOC_CRC_SEQ: return "crc-sequence";
    case CAN_ERR_PROT_LOC_CRC_DEL: return "crc-delimiter";
    case CAN_ERR_PROT_LOC_ACK: return "ack-slot";
    case CAN_ERR_PROT_LOC_ACK_DEL: return "ack-delimiter";
    case CAN_ERR_PROT_LOC_EOF: return "end-of-frame";
    case CAN_ERR_PROT_LOC_INTERM: return "intermission";
    default: return "unspecified";
  }
}

std::string protocol_detail(std::uint8_t type, std::uint8_t loc) {
  std::string s = "protocol:";
  if (type == CAN_ERR_PROT_UNSPEC) append(s, "unspecified");
  if (type & CAN_ERR_PROT_BIT) append(s, "bit");
  if (type & CAN_ERR_PROT_FORM) append(s, "form");
  if (type & CAN_ERR_PROT_STUFF) append(s, "stuff");
  if (type & CAN_ERR_PROT_BIT0) append(s, "bit0");
  if (type & CAN_ERR_PROT_BIT1) append(s, "bit1");
  if (type & CAN_ERR_PROT_OVERLOAD) append(s, "overload");
  if (type & CAN_ERR_PROT_ACTIVE) append(s, "active-error");
  if (type & CAN_ERR_PROT_TX) append(s, "on-transmission");
  s += " at ";
  s += protocol_location(loc);
  return s;
}

std::string transceiver_detail(std::uint8_t d) {
  const char* canh = "";
  switch (d & 0x0F) {
    case CAN_ERR_TRX_CANH_NO_WIRE: canh = " CANH-no-wire"; break;
    case CAN_ERR_TRX_CANH_SHORT_TO_BAT: canh = " CANH-short-to-bat"; break;
    case CAN_ERR_TRX_CANH_SHORT_TO_VCC: canh = " CANH-short-to-vcc"; break;
    case CAN_ERR_TRX_CANH_SHORT_TO_GND: canh = " CANH-short-to-gnd"; break;
    default: break;
  }
  const char* canl = "";
  switch (d & 0xF0) {
    case CAN_ERR_TRX_CANL_NO_WIRE: canl = " CANL-no-wire"; break;
    case CAN_ERR_TRX_CANL_SHORT_TO_BAT: canl = " CANL-short-to-bat"; break;
    case CAN_ERR_TRX_CANL_SHORT_TO_VCC: canl = " CANL-short-to-vcc"; break;
    case CAN_ERR_TRX_CANL_SHORT_TO_GND: canl = " CANL-short-to-gnd"; break;
    case CAN_ERR_TRX_CANL_SHORT_TO_CANH: canl = " CANL-short-to-CANH"; break;
    default: break;
  }
  std::string s = "transceiver:";
  s += canh;
  s += canl;
  if (*canh == '\0' && *canl == '\0') s += " unspecified";
  return s;
}

}  // namespace

BusEvent decode_error_frame(const can_frame& frame, api::Time t) {
  const std::uint32_t cls = frame.can_id & CAN_ERR_MASK;
  std::uint8_t d[CAN_ERR_DLC] = {};
  std::memcpy(d, frame.data, std::min<std::size_t>(frame.can_dlc, CAN_ERR_DLC));
  std::string detail;
  char buf[64];
  if (cls & CAN_ERR_TX_TIMEOUT) append_class(detail, "tx timeout");
  if (cls & CAN_ERR_LOSTARB) {
    if (d[0] == CAN_ERR_LOSTARB_UNSPEC) {
      append_class(detail, "lost arbitration");
    } else {
      std::snprintf(buf, sizeof buf, "lost arbitration at bit %u", static_cast<unsigned>(d[0]));
      append_class(detail, buf);
    }
  }
  if (cls & CAN_ERR_CRTL) append_class(detail, controller_detail(d[1]));
  if (cls & CAN_ERR_PROT) append_class(detail, protocol_detail(d[2], d[3]));
  if (cls & CAN_ERR_TRX) append_class(detail, transceiver_detail(d[4]));
  if (cls & CAN_ERR_ACK) append_class(detail, "no ack on transmission (is anyone else on the bus? termination?)");
  if (cls & CAN_ERR_BUSOFF) append_class(detail, "bus-off");
  if (cls & CAN_ERR_BUSERROR) append_class(detail, "bus error");
  if (cls & CAN_ERR_RESTARTED) append_class(detail, "controller restarted");
  if (cls & CAN_ERR_CNT) {
    std::snprintf(buf, sizeof buf, "tx/rx error counters %u/%u", static_cast<unsigned>(d[6]),
                  static_cast<unsigned>(d[7]));
    append_class(detail, buf);
  }
  if (detail.empty()) {
    std::snprintf(buf, sizeof buf, "error frame 0x%08X", static_cast<unsigned>(cls));
    detail = buf;
  }
  BusEvent::Kind kind = BusEvent::Kind::kErrorFrame;
  if (cls & CAN_ERR_BUSOFF) {
    kind = BusEvent::Kind::kBusOff;
  } else if (cls & CAN_ERR_RESTARTED) {
    kind = BusEvent::Kind::kRestarted;
  }
  return BusEvent{kind, std::move(detail), t};
}

struct SocketCanBus::State {
  explicit State(SocketCanOptions o) : options(std::move(o)) {}

  void fail(std::string message) {
    std::lock_guard<std::mutex> lock(mutex);
    error = std::move(message);
  }
  void on_readable();
  void emit(const BusEvent& event) {
    if (on_event) on_event(event);
  }

  const SocketCanOptions options;
  FrameHandler on_frame;
  EventHandler on_event;
  internal::Fd socket;
  internal::PollThread thread;

  mutable std::mutex mutex;  // guards stats and error
  CanBusStats stats;
  std::string error;
};

void SocketCanBus::State::on_readable() {
  while (!thread.stopping()) {
    can_frame frame{};
    iovec iov{&frame, sizeof frame};
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec)) + 64];
    msghdr msg{};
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
      // ENETDOWN: the interface went down; poll would report it again at once, so say it and
      // stop reading until it becomes readable for real.
      emit(BusEvent{BusEvent::Kind::kIoError, options.interface + ": receive: " + ec.message(),
                    options.clock()});
      return;
    }
    const api::Time t = internal::rx_time(msg, options.clock);
    if (static_cast<std::size_t>(n) != sizeof frame || frame.can_dlc > CAN_MAX_DLEN) {
      {
        std::lock_guard<std::mutex> lock(mutex);
        ++stats.malformed;
      }
      emit(BusEvent{BusEvent::Kind::kMalformed,
                    options.interface + ": frame of " + std::to_string(n) + " bytes dropped", t});
      continue;
    }
    if (frame.can_id & CAN_ERR_FLAG) {
      BusEvent event = decode_error_frame(frame, t);
      {
        std::lock_guard<std::mutex> lock(mutex);
        ++stats.error_frames;
        if (event.kind == BusEvent::Kind::kBusOff) stats.bus_off = true;
        if (event.kind == BusEvent::Kind::kRestarted) stats.bus_off = false;
      }
      event.detail = options.interface + ": " + event.detail;
      emit(event);
      continue;
    }
    {
      std::lock_guard<std::mutex> lock(mutex);
      ++stats.rx_frames;
    }
    if (on_frame) on_frame(frame, t);
  }
}

SocketCanBus::SocketCanBus(SocketCanOptions options)
    : state_(std::make_unique<State>(std::move(options))) {}

SocketCanBus::~SocketCanBus() { stop(); }

void SocketCanBus::set_handlers(FrameHandler on_frame, EventHandler on_event) {
  state_->on_frame = std::move(on_frame);
  state_->on_event = std::move(on_event);
}

bool SocketCanBus::interface_exists(const std::string& interface) {
  return interface.size() < IFNAMSIZ && ::if_nametoindex(interface.c_str()) != 0;
}

std::error_code SocketCanBus::start() {
  State& s = *state_;
  if (s.socket.valid()) return {};
  const std::string& ifname = s.options.interface;
  if (ifname.empty() || ifname.size() >= IFNAMSIZ) {
    s.fail("CAN interface name '" + ifname + "' is empty or longer than " +
           std::to_string(IFNAMSIZ - 1) + " characters");
    return std::make_error_code(std::errc::invalid_argument);
  }
  const unsigned index = ::if_nametoindex(ifname.c_str());
  if (index == 0) {
    s.fail("CAN interface '" + ifname + "' not found (ip link show " + ifname + ")");
    return std::make_error_code(std::errc::no_such_device);
  }
  internal::Fd fd(::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW));
  if (!fd.valid()) {
    const std::error_code ec = internal::last_errno();
    s.fail("SocketCAN socket for '" + ifname + "': " + ec.message() +
           (ec == std::errc::address_family_not_supported ? " (modprobe can-raw)" : ""));
    return ec;
  }
  auto setopt = [&](int level, int name, const void* value, socklen_t size, const char* what) {
    if (::setsockopt(fd.get(), level, name, value, size) == 0) return std::error_code{};
    const std::error_code ec = internal::last_errno();
    s.fail(ifname + ": setting " + what + ": " + ec.message());
    return ec;
  };
  std::vector<can_filter> filters;
  for (const CanFilter& f : s.options.filters) filters.push_back(can_filter{f.id, f.mask});
  if (!filters.empty()) {
    if (auto ec = setopt(SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(),
                         static_cast<socklen_t>(filters.size() * sizeof(can_filter)), "receive filters")) {
      return ec;
    }
  }
  const can_err_mask_t err_mask = s.options.error_mask & CAN_ERR_MASK;
  if (auto ec = setopt(SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask, "error mask")) return ec;
  const int own = s.options.receive_own_messages ? 1 : 0;
  if (auto ec = setopt(SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &own, sizeof own, "receive own messages")) return ec;
  if (auto ec = internal::enable_rx_timestamps(fd.get())) {
    s.fail(ifname + ": enabling receive timestamps: " + ec.message());
    return ec;
  }
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(index);
  if (::bind(fd.get(), reinterpret_cast<const sockaddr*>(&addr), sizeof addr) < 0) {
    const std::error_code ec = internal::last_errno();
    s.fail("binding to CAN interface '" + ifname + "': " + ec.message() +
           (ec == std::errc::no_such_device ? " (is it a CAN interface? ip -details link show " + ifname + ")"
                                            : ""));
    return ec;
  }
  {
    std::lock_guard<std::mutex> lock(s.mutex);
    s.socket = std::move(fd);
  }
  const std::error_code ec = s.thread.start(
      s.socket.get(), [&s] { s.on_readable(); },
      [&s](std::error_code e) {
        {
          std::lock_guard<std::mutex> lock(s.mutex);
          ++s.stats.rx_errors;
        }
        s.emit(BusEvent{BusEvent::Kind::kIoError, s.options.interface + ": poll: " + e.message(),
                        s.options.clock()});
      });
  if (ec) {
    s.fail(ifname + ": starting the receive thread: " + ec.message());
    std::lock_guard<std::mutex> lock(s.mutex);
    s.socket.reset();
    return ec;
  }
  {
    std::lock_guard<std::mutex> lock(s.mutex);
    s.error.clear();
  }
  return {};
}

void SocketCanBus::stop() {
  State& s = *state_;
  if (s.thread.on_this_thread()) {
    s.thread.stop();  // only asks; the socket stays open until a stop() from another thread
    return;
  }
  s.thread.stop();
  std::lock_guard<std::mutex> lock(s.mutex);
  s.socket.reset();
}

std::error_code SocketCanBus::send(const can_frame& frame) {
  State& s = *state_;
  // The lock keeps stop() from closing the socket under us; the write never blocks.
  std::lock_guard<std::mutex> lock(s.mutex);
  std::error_code ec;
  if (!s.socket.valid()) {
    ec = std::make_error_code(std::errc::not_connected);
  } else {
    const ssize_t n = ::send(s.socket.get(), &frame, sizeof frame, MSG_DONTWAIT);
    if (n == static_cast<ssize_t>(sizeof frame)) {
      ++s.stats.tx_frames;
      return {};
    }
    ec = n < 0 ? internal::last_errno() : std::make_error_code(std::errc::message_size);
  }
  ++s.stats.tx_errors;
  s.error = s.options.interface + ": send " + to_string(frame) + ": " + ec.message();
  if (ec == std::errc::no_buffer_space || ec == std::errc::resource_unavailable_try_again) {
    s.error += " (transmit queue full: is the bus up, terminated and acknowledged?)";
  }
  return ec;
}

CanBusStats SocketCanBus::stats() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  return state_->stats;
}

std::string SocketCanBus::name() const { return state_->options.interface; }

std::string SocketCanBus::last_error() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  return state_->error;
}

}  // namespace drive
