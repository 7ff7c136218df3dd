#pragma once
/// @file
/// The PDO layout the master configures at start-up and uses to encode RPDOs and decode TPDOs:
/// which objects travel in which PDO at which byte offset.

#include <linux/can.h>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "drive/protocol.hpp"

namespace drive::canopen {

/// One PDO: its number (1-512), COB-ID base (+ node id), transmission type and mapped objects.
struct PdoConfig {
  std::uint16_t number = 1;           ///< PDO number: communication object 0x1400/0x1800 + number - 1
  std::uint32_t cob_id_base = 0;      ///< COB-ID = cob_id_base + node id
  std::uint8_t transmission_type = protocol::kTransmissionEverySync;  ///< 1: every SYNC
  std::vector<std::uint32_t> entries;  ///< protocol::mapping_entry(index, sub, bits), in frame order
};

/// The project's layout (issue 5): RPDO1 = 0x6040 + 0x6060, RPDO2 = 0x60FF, TPDO1 = 0x6041 +
/// 0x6061, TPDO2 = 0x6064 + 0x606C; every PDO synchronous (transmission type 1).
struct PdoLayout {
  std::vector<PdoConfig> rpdos;  ///< master -> node
  std::vector<PdoConfig> tpdos;  ///< node -> master
  static PdoLayout standard();
};

/// Where one object sits in the layout.
struct PdoSlot {
  bool is_tpdo = false;
  std::size_t pdo = 0;        ///< index into rpdos / tpdos
  std::uint8_t offset = 0;    ///< byte offset in the frame
  std::uint8_t bytes = 0;     ///< 1, 2 or 4
};

/// Finds objects in a layout; validates it (lengths <= 8 bytes, byte-aligned entries).
class PdoCodec {
 public:
  /// Throws std::invalid_argument on a layout that cannot work or lacks a required object.
  explicit PdoCodec(PdoLayout layout);
  const PdoLayout& layout() const { return layout_; }
  /// The slot of `index` (sub 0), if mapped.
  std::optional<PdoSlot> find(std::uint16_t index) const;
  /// Frame length of a PDO.
  std::uint8_t length(bool tpdo, std::size_t pdo) const;

 private:
  PdoLayout layout_;
};

/// Little-endian helpers for CANopen payloads.
inline std::uint32_t get_le(const std::uint8_t* p, std::size_t n) {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < n; ++i) v |= static_cast<std::uint32_t>(p[i]) << (8 * i);
  return v;
}
inline void put_le(std::uint8_t* p, std::uint32_t v, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}

}  // namespace drive::canopen
