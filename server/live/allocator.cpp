#include "server/live/allocator.hpp"

#include <cstdlib>
#include <cstring>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace server::live {

namespace {
constexpr std::size_t kMmapThreshold = std::size_t{16} << 20;
constexpr std::size_t kTrimThreshold = std::size_t{64} << 20;
}  // namespace

std::string AllocatorSetting::describe() const {
  if (!applied) return "allocator: glibc defaults (not glibc, or GLIBC_TUNABLES sets malloc tunables)";
  return "allocator: mmap threshold " + std::to_string(mmap_threshold_bytes >> 20) + " MiB, trim threshold " +
         std::to_string(trim_threshold_bytes >> 20) + " MiB (image buffers reused, not faulted in every frame)";
}

AllocatorSetting keep_image_memory() {
  AllocatorSetting s;
#if defined(__GLIBC__)
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  if (tunables && std::strstr(tunables, "glibc.malloc.")) return s;
  // Both: setting either one fixes both (no dynamic adjustment any more), and either alone keeps
  // the faults (a fixed 128 kB mmap threshold maps and unmaps every image; a fixed 128 kB trim
  // threshold trims after every frame).
  if (mallopt(M_MMAP_THRESHOLD, static_cast<int>(kMmapThreshold)) == 1 &&
      mallopt(M_TRIM_THRESHOLD, static_cast<int>(kTrimThreshold)) == 1) {
    s.applied = true;
    s.mmap_threshold_bytes = kMmapThreshold;
    s.trim_threshold_bytes = kTrimThreshold;
  }
#endif
  return s;
}

}  // namespace server::live
