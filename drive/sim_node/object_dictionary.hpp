#pragma once
// The simulated node's object dictionary: typed entries keyed by (index, subindex), their
// little-endian wire encoding and write validation by type and range. Object-specific rules
// (PDO parameters, modes) live in the node. Internal to drive_sim_node.

#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "drive/protocol.hpp"

namespace drive::sim::detail {

enum class Type : std::uint8_t { kU8, kU16, kU32, kI8, kI16, kI32, kString };
enum class Access : std::uint8_t { kRo, kRw, kConst };

/// Bytes on the wire of a numeric type (0 for strings: variable).
std::size_t type_size(Type type);

struct Entry {
  Type type = Type::kU32;
  Access access = Access::kRo;
  bool map_rx = false;  ///< may be mapped into an RPDO
  bool map_tx = false;  ///< may be mapped into a TPDO
  std::int64_t value = 0;
  std::string text;     ///< kString only
  std::int64_t min = 0;  ///< write range (numeric)
  std::int64_t max = 0;
};

constexpr std::uint32_t od_key(std::uint16_t index, std::uint8_t sub) {
  return (static_cast<std::uint32_t>(index) << 8) | sub;
}

/// The full range of a type, for Entry::min/max.
std::int64_t type_min(Type type);
std::int64_t type_max(Type type);

class ObjectDictionary {
 public:
  /// Adds or replaces an entry; min/max default to the type's range when both are 0.
  void add(std::uint16_t index, std::uint8_t sub, Entry entry);
  /// Removes every entry with index in [first, last].
  void erase_range(std::uint16_t first, std::uint16_t last);

  /// The entry, or the abort code that says why not (no object / no subindex).
  Entry* find(std::uint16_t index, std::uint8_t sub, protocol::SdoAbort* why = nullptr);
  const Entry* find(std::uint16_t index, std::uint8_t sub) const;
  std::int64_t value(std::uint16_t index, std::uint8_t sub) const;  ///< 0 if missing
  void set(std::uint16_t index, std::uint8_t sub, std::int64_t value);  ///< if present

  /// Little-endian bytes of an entry's value (a string's characters, no terminator).
  static std::vector<std::uint8_t> encode(const Entry& entry);
  /// Decodes `size` bytes (1, 2 or 4) as `type`, sign-extending signed types.
  static std::int64_t decode(Type type, const std::uint8_t* bytes);
  /// Checks a write of `data` into `entry` by access, length and range, without storing it.
  static std::optional<protocol::SdoAbort> check_write(const Entry& entry, const std::vector<std::uint8_t>& data,
                                                       std::int64_t* decoded);

  const std::map<std::uint32_t, Entry>& entries() const { return entries_; }

 private:
  std::map<std::uint32_t, Entry> entries_;
};

}  // namespace drive::sim::detail
