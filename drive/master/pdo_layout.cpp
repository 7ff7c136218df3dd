#include "drive/pdo_layout.hpp"

#include <stdexcept>

namespace drive::canopen {

using protocol::mapping_entry;

PdoLayout PdoLayout::standard() {
  PdoLayout l;
  l.rpdos.push_back({1, protocol::kRpdo1Base, protocol::kTransmissionEverySync,
                     {mapping_entry(protocol::kControlword, 0, 16), mapping_entry(protocol::kModesOfOperation, 0, 8)}});
  l.rpdos.push_back({2, protocol::kRpdo2Base, protocol::kTransmissionEverySync,
                     {mapping_entry(protocol::kTargetVelocity, 0, 32)}});
  l.tpdos.push_back({1, protocol::kTpdo1Base, protocol::kTransmissionEverySync,
                     {mapping_entry(protocol::kStatusword, 0, 16), mapping_entry(protocol::kModesDisplay, 0, 8)}});
  l.tpdos.push_back({2, protocol::kTpdo2Base, protocol::kTransmissionEverySync,
                     {mapping_entry(protocol::kPositionActual, 0, 32), mapping_entry(protocol::kVelocityActual, 0, 32)}});
  return l;
}

namespace {
void validate(const std::vector<PdoConfig>& pdos, const char* kind) {
  for (const auto& p : pdos) {
    if (p.number < 1 || p.number > 512) throw std::invalid_argument(std::string(kind) + ": PDO number out of 1-512");
    if (p.entries.empty() || p.entries.size() > 8) throw std::invalid_argument(std::string(kind) + ": 1-8 entries per PDO");
    unsigned bits = 0;
    for (std::uint32_t e : p.entries) {
      const unsigned b = e & 0xFF;
      if (b != 8 && b != 16 && b != 32) throw std::invalid_argument(std::string(kind) + ": entries must be 8, 16 or 32 bits");
      bits += b;
    }
    if (bits > 64) throw std::invalid_argument(std::string(kind) + ": PDO longer than 8 bytes");
  }
}
}  // namespace

PdoCodec::PdoCodec(PdoLayout layout) : layout_(std::move(layout)) {
  validate(layout_.rpdos, "RPDO");
  validate(layout_.tpdos, "TPDO");
  for (std::uint16_t required : {protocol::kControlword, protocol::kModesOfOperation, protocol::kTargetVelocity,
                                 protocol::kStatusword, protocol::kPositionActual, protocol::kVelocityActual}) {
    if (!find(required)) throw std::invalid_argument("PDO layout lacks a required object");
  }
}

std::optional<PdoSlot> PdoCodec::find(std::uint16_t index) const {
  for (int t = 0; t < 2; ++t) {
    const auto& pdos = t ? layout_.tpdos : layout_.rpdos;
    for (std::size_t i = 0; i < pdos.size(); ++i) {
      std::uint8_t offset = 0;
      for (std::uint32_t e : pdos[i].entries) {
        const auto bytes = static_cast<std::uint8_t>((e & 0xFF) / 8);
        if ((e >> 16) == index) return PdoSlot{t == 1, i, offset, bytes};
        offset = static_cast<std::uint8_t>(offset + bytes);
      }
    }
  }
  return std::nullopt;
}

std::uint8_t PdoCodec::length(bool tpdo, std::size_t pdo) const {
  const auto& p = (tpdo ? layout_.tpdos : layout_.rpdos).at(pdo);
  unsigned bits = 0;
  for (std::uint32_t e : p.entries) bits += e & 0xFF;
  return static_cast<std::uint8_t>(bits / 8);
}

}  // namespace drive::canopen
