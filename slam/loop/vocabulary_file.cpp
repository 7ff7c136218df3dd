// The vocabulary file (docs/loop.md, "Vocabulary file"), little-endian:
//   magic "RBTVOCAB" (8 bytes), u32 version (1), u32 branching, u32 levels, u32 descriptor bytes
//   (32), u32 node count N (root included), u32 word count W,
//   u8 child count of each of the N nodes (breadth-first order),
//   32-byte center of nodes 1..N-1,
//   f32 idf weight of each of the W words (the leaves in node order),
//   u64 FNV-1a hash of every byte before it.
// load() checks all of it before building anything, so a bad file is an error, never a crash.

#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <system_error>

#include "vocabulary_impl.hpp"

namespace slam::loop {

namespace {

constexpr char kMagic[8] = {'R', 'B', 'T', 'V', 'O', 'C', 'A', 'B'};
constexpr std::uint32_t kVersion = 1;
constexpr std::size_t kHeaderBytes = 8 + 6 * 4;
constexpr std::size_t kDescriptorBytes = 32;

std::uint64_t fnv1a(const std::uint8_t* data, std::size_t n) {
  std::uint64_t h = 14695981039346656037ull;
  for (std::size_t i = 0; i < n; ++i) {
    h ^= data[i];
    h *= 1099511628211ull;
  }
  return h;
}

void put_u32(std::vector<std::uint8_t>* out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
void put_u64(std::vector<std::uint8_t>* out, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) out->push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
std::uint32_t get_u32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | static_cast<std::uint32_t>(p[1]) << 8 |
         static_cast<std::uint32_t>(p[2]) << 16 | static_cast<std::uint32_t>(p[3]) << 24;
}
std::uint64_t get_u64(const std::uint8_t* p) {
  return static_cast<std::uint64_t>(get_u32(p)) | static_cast<std::uint64_t>(get_u32(p + 4)) << 32;
}

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& what) {
  throw std::runtime_error("vocabulary file " + path.string() + ": " + what);
}

}  // namespace

void Vocabulary::save(const std::filesystem::path& path) const {
  const Impl& v = *impl_;
  std::vector<std::uint8_t> bytes(std::begin(kMagic), std::end(kMagic));
  put_u32(&bytes, kVersion);
  put_u32(&bytes, static_cast<std::uint32_t>(v.branching));
  put_u32(&bytes, static_cast<std::uint32_t>(v.levels));
  put_u32(&bytes, static_cast<std::uint32_t>(kDescriptorBytes));
  put_u32(&bytes, static_cast<std::uint32_t>(v.child_count.size()));
  put_u32(&bytes, static_cast<std::uint32_t>(v.weights.size()));
  bytes.insert(bytes.end(), v.child_count.begin(), v.child_count.end());
  for (std::size_t i = 1; i < v.descriptors.size(); ++i) {
    bytes.insert(bytes.end(), v.descriptors[i].begin(), v.descriptors[i].end());
  }
  for (float w : v.weights) {
    std::uint32_t u;
    std::memcpy(&u, &w, 4);
    put_u32(&bytes, u);
  }
  put_u64(&bytes, fnv1a(bytes.data(), bytes.size()));

  std::filesystem::path tmp = path;
  tmp += ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) fail(path, "cannot open " + tmp.string() + " for writing");
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) fail(path, "write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) fail(path, "cannot rename " + tmp.string() + ": " + ec.message());
}

Vocabulary Vocabulary::load(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot be opened");
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) fail(path, "read error");

  if (bytes.size() < sizeof(kMagic) || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    fail(path, "not a vocabulary file (no RBTVOCAB magic)");
  }
  if (bytes.size() < kHeaderBytes) fail(path, "truncated header (" + std::to_string(bytes.size()) + " bytes)");
  const std::uint32_t version = get_u32(&bytes[8]);
  if (version != kVersion) {
    fail(path, "format version " + std::to_string(version) + ", this build reads version " + std::to_string(kVersion));
  }
  const std::uint32_t branching = get_u32(&bytes[12]);
  const std::uint32_t levels = get_u32(&bytes[16]);
  const std::uint32_t descriptor_bytes = get_u32(&bytes[20]);
  const std::uint32_t nodes = get_u32(&bytes[24]);
  const std::uint32_t words = get_u32(&bytes[28]);
  const bool empty = branching == 0 && levels == 0 && nodes == 1 && words == 0;  // Vocabulary()
  if (!empty && (branching < 2 || branching > 64 || levels < 1 || levels > 8)) {
    fail(path, "corrupt header (branching " + std::to_string(branching) + ", levels " + std::to_string(levels) + ")");
  }
  if (descriptor_bytes != kDescriptorBytes) {
    fail(path, "descriptors of " + std::to_string(descriptor_bytes) + " bytes, expected 32 (ORB)");
  }
  if (nodes < 1) fail(path, "corrupt header (no nodes)");
  const std::uint64_t expected = kHeaderBytes + std::uint64_t{nodes} + (std::uint64_t{nodes} - 1) * kDescriptorBytes +
                                 std::uint64_t{words} * 4 + 8;
  if (bytes.size() < expected) {
    fail(path, "truncated (" + std::to_string(bytes.size()) + " bytes, the header announces " +
                   std::to_string(expected) + ")");
  }
  if (bytes.size() > expected) {
    fail(path, "corrupt (" + std::to_string(bytes.size() - expected) + " bytes after the end)");
  }
  if (fnv1a(bytes.data(), expected - 8) != get_u64(&bytes[expected - 8])) fail(path, "corrupt (checksum mismatch)");

  auto impl = std::make_unique<Impl>();
  impl->branching = static_cast<int>(branching);
  impl->levels = static_cast<int>(levels);
  const std::uint8_t* p = bytes.data() + kHeaderBytes;
  impl->child_count.assign(p, p + nodes);
  p += nodes;
  // The tree must be consistent before finish_structure() walks it.
  std::uint64_t children = 0;
  for (std::uint32_t i = 0; i < nodes; ++i) {
    // Breadth-first order: every node but the root is a child of a node before it.
    if (i > 0 && 1 + children <= i) fail(path, "corrupt tree (a node without a parent)");
    if (impl->child_count[i] > branching) fail(path, "corrupt tree (node with more than k children)");
    children += impl->child_count[i];
    if (impl->child_count[i] > 0 && children > std::uint64_t{nodes} - 1) fail(path, "corrupt tree (children past the end)");
  }
  if (children != std::uint64_t{nodes} - 1) fail(path, "corrupt tree (child counts do not add up to the nodes)");
  impl->descriptors.resize(nodes);
  for (std::uint32_t i = 1; i < nodes; ++i) {
    std::memcpy(impl->descriptors[i].data(), p, kDescriptorBytes);
    p += kDescriptorBytes;
  }
  impl->weights.resize(words);
  for (std::uint32_t w = 0; w < words; ++w) {
    const std::uint32_t u = get_u32(p);
    p += 4;
    std::memcpy(&impl->weights[w], &u, 4);
    if (!std::isfinite(impl->weights[w]) || impl->weights[w] < 0.0f) fail(path, "corrupt weights");
  }
  impl->finish_structure();
  for (std::uint32_t i = 1; i < nodes; ++i) {
    if (impl->depth[i] > levels) fail(path, "corrupt tree (deeper than its levels)");
  }
  if (impl->node_of_word.size() != words) {
    fail(path, "corrupt tree (" + std::to_string(impl->node_of_word.size()) + " leaves for " + std::to_string(words) +
                   " words)");
  }
  return Vocabulary(std::move(impl));
}

}  // namespace slam::loop
