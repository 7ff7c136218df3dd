#include "object_dictionary.hpp"

namespace drive::sim::detail {

using protocol::SdoAbort;

std::size_t type_size(Type type) {
  switch (type) {
    case Type::kU8:
    case Type::kI8: return 1;
    case Type::kU16:
    case Type::kI16: return 2;
    case Type::kU32:
    case Type::kI32: return 4;
    case Type::kString: return 0;
  }
  return 0;
}

std::int64_t type_min(Type type) {
  switch (type) {
    case Type::kI8: return INT8_MIN;
    case Type::kI16: return INT16_MIN;
    case Type::kI32: return INT32_MIN;
    default: return 0;
  }
}

std::int64_t type_max(Type type) {
  switch (type) {
    case Type::kU8: return UINT8_MAX;
    case Type::kU16: return UINT16_MAX;
    case Type::kU32: return UINT32_MAX;
    case Type::kI8: return INT8_MAX;
    case Type::kI16: return INT16_MAX;
    case Type::kI32: return INT32_MAX;
    case Type::kString: return 0;
  }
  return 0;
}

void ObjectDictionary::add(std::uint16_t index, std::uint8_t sub, Entry entry) {
  if (entry.min == 0 && entry.max == 0) {
    entry.min = type_min(entry.type);
    entry.max = type_max(entry.type);
  }
  entries_[od_key(index, sub)] = std::move(entry);
}

void ObjectDictionary::erase_range(std::uint16_t first, std::uint16_t last) {
  entries_.erase(entries_.lower_bound(od_key(first, 0)), entries_.upper_bound(od_key(last, 0xFF)));
}

Entry* ObjectDictionary::find(std::uint16_t index, std::uint8_t sub, SdoAbort* why) {
  auto it = entries_.find(od_key(index, sub));
  if (it != entries_.end()) return &it->second;
  if (why) {
    auto lo = entries_.lower_bound(od_key(index, 0));
    const bool index_exists = lo != entries_.end() && (lo->first >> 8) == index;
    *why = index_exists ? SdoAbort::kNoSubindex : SdoAbort::kNoObject;
  }
  return nullptr;
}

const Entry* ObjectDictionary::find(std::uint16_t index, std::uint8_t sub) const {
  auto it = entries_.find(od_key(index, sub));
  return it == entries_.end() ? nullptr : &it->second;
}

std::int64_t ObjectDictionary::value(std::uint16_t index, std::uint8_t sub) const {
  const Entry* e = find(index, sub);
  return e ? e->value : 0;
}

void ObjectDictionary::set(std::uint16_t index, std::uint8_t sub, std::int64_t value) {
  if (Entry* e = find(index, sub)) e->value = value;
}

std::vector<std::uint8_t> ObjectDictionary::encode(const Entry& entry) {
  if (entry.type == Type::kString) return {entry.text.begin(), entry.text.end()};
  const std::size_t n = type_size(entry.type);
  std::vector<std::uint8_t> out(n);
  const auto u = static_cast<std::uint64_t>(entry.value);
  for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<std::uint8_t>(u >> (8 * i));
  return out;
}

std::int64_t ObjectDictionary::decode(Type type, const std::uint8_t* bytes) {
  const std::size_t n = type_size(type);
  std::uint64_t u = 0;
  for (std::size_t i = 0; i < n; ++i) u |= static_cast<std::uint64_t>(bytes[i]) << (8 * i);
  switch (type) {
    case Type::kI8: return static_cast<std::int8_t>(u);
    case Type::kI16: return static_cast<std::int16_t>(u);
    case Type::kI32: return static_cast<std::int32_t>(u);
    default: return static_cast<std::int64_t>(u);
  }
}

std::optional<SdoAbort> ObjectDictionary::check_write(const Entry& entry, const std::vector<std::uint8_t>& data,
                                                      std::int64_t* decoded) {
  if (entry.access != Access::kRw) return SdoAbort::kReadOnly;
  if (entry.type == Type::kString) return std::nullopt;
  const std::size_t n = type_size(entry.type);
  if (data.size() > n) return SdoAbort::kLengthTooHigh;
  if (data.size() < n) return SdoAbort::kLengthTooLow;
  const std::int64_t v = decode(entry.type, data.data());
  if (v < entry.min) return SdoAbort::kValueTooLow;
  if (v > entry.max) return SdoAbort::kValueTooHigh;
  if (decoded) *decoded = v;
  return std::nullopt;
}

}  // namespace drive::sim::detail
