#pragma once
/// @file
/// CAN frames between processes over UDP, in the manner of cannelloni (not wire-compatible with
/// it): a separate simulated-drive process can stand in for the hardware on a machine without a
/// CAN device. Datagram format (all integers big-endian):
///
///     offset 0  u8   magic/version  kUdpTunnelMagic (0xC5: version 1 of this format)
///     offset 1  u16  sequence       +1 per datagram sent by an endpoint, wrapping at 65536
///     offset 3  u8   frame count    0..255
///     then per frame:  u32 can_id (with CAN_EFF_FLAG / CAN_RTR_FLAG / CAN_ERR_FLAG as in
///                      struct can_frame), u8 dlc (0..8), dlc data bytes (none for RTR frames)
///
/// The receiver checks the sequence: a gap is reported as BusEvent kDatagramLost and counted in
/// stats().lost (in datagrams: a lost datagram's frame count is unknown); a datagram a little
/// behind the expected number (reordered, duplicated) is dropped, counted in stats().late
/// and reported as kDatagramLost with "late" in the detail;
/// one far behind (> 256) means the peer restarted and resynchronizes silently. A datagram that
/// does not decode (wrong magic, truncated, dlc > 8, bytes left over) is dropped whole, counted in
/// stats().malformed and reported as kMalformed; so is one from an address other than the peer.
/// A malformed datagram whose header still reads (magic right, 4 bytes) takes part in the
/// sequence check, so its frames count as malformed, not also as lost.

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "drive/can/can_bus.hpp"

namespace drive {

inline constexpr std::uint8_t kUdpTunnelMagic = 0xC5;
inline constexpr std::size_t kUdpTunnelHeaderBytes = 4;
/// Frames per datagram sent by send_batch(): 100 x 13 bytes + 4 stays under a 1400-byte MTU.
inline constexpr std::size_t kUdpTunnelMaxFramesPerDatagram = 100;

/// An IPv4 address and port.
struct UdpEndpoint {
  std::string address = "127.0.0.1";  ///< dotted quad (no name lookup)
  std::uint16_t port = 0;             ///< 0 when binding: the kernel picks a free port

  /// "127.0.0.1:20000"
  std::string to_string() const;
  /// Parses "address:port"; throws std::invalid_argument with the text on anything else.
  static UdpEndpoint parse(const std::string& text);
  bool operator==(const UdpEndpoint&) const = default;
};

struct UdpTunnelOptions {
  UdpEndpoint bind;  ///< local address; port 0 (default) picks a free one, see local_endpoint()
  UdpEndpoint peer;  ///< where frames go and the only source accepted; may be set later (set_peer)
  Clock clock = steady_now;  ///< base of receive stamps (kernel stamps moved onto it)
};

class UdpTunnelBus final : public CanBus {
 public:
  explicit UdpTunnelBus(UdpTunnelOptions options);
  ~UdpTunnelBus() override;

  void set_handlers(FrameHandler on_frame, EventHandler on_event) override;
  /// Binds the socket and starts the receive thread; last_error() tells what failed.
  std::error_code start() override;
  void stop() override;
  /// One datagram per frame, sent at once without blocking: a full socket buffer is an error
  /// counted in tx_errors. std::errc::not_connected before start() or without a peer port.
  std::error_code send(const can_frame& frame) override;
  /// Several frames per datagram (kUdpTunnelMaxFramesPerDatagram at most each), in order.
  std::error_code send_batch(std::span<const can_frame> frames);
  CanBusStats stats() const override;
  /// "udp:127.0.0.1:40000>127.0.0.1:40001" (local > peer)
  std::string name() const override;
  std::string last_error() const override;

  /// The bound address after start(), with the port the kernel picked for port 0.
  UdpEndpoint local_endpoint() const;
  /// Changes the peer (thread-safe): for endpoints that learn each other's ports after binding.
  void set_peer(const UdpEndpoint& peer);

 private:
  struct State;
  std::unique_ptr<State> state_;
};

/// The codec, public so that tests and tools can build and read datagrams themselves.
namespace udp_tunnel {

/// One datagram; at most 255 frames (throws std::invalid_argument beyond). A frame's dlc above 8
/// is clamped to 8.
std::vector<std::uint8_t> encode(std::uint16_t sequence, std::span<const can_frame> frames);

struct Datagram {
  std::uint16_t sequence = 0;
  std::vector<can_frame> frames;
};
/// Decodes a datagram; nullopt with `error` set ("wrong magic 0x41", "truncated in frame 2 of 3",
/// "dlc 9 > 8 in frame 1", "7 bytes after the last frame") when it does not decode.
std::optional<Datagram> decode(std::span<const std::uint8_t> bytes, std::string* error = nullptr);

}  // namespace udp_tunnel

}  // namespace drive
