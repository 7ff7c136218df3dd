#pragma once
/// @file
/// The allocator setting live image input needs (bench/RESULTS.md "Live input: ros2 source").
/// glibc gives the free memory at the top of a heap back to the kernel once it exceeds the trim
/// threshold, which by default follows the largest block freed so far (twice the mmap threshold,
/// which rises to that block's size: ~2 MB with 640x480 images). Images of a few hundred kB
/// allocated and freed 30 times a second (Cyclone's receive buffers and samples, the one copy into
/// api::Image) then have their pages discarded (madvise) and faulted back in on every frame: ~700
/// page faults, 7-10 ms a frame in Cyclone's receive thread on the bench machine. With fixed
/// thresholds the freed blocks stay in the process and are reused.

#include <cstddef>
#include <string>

namespace server::live {

struct AllocatorSetting {
  /// false: not glibc, or GLIBC_TUNABLES sets malloc tunables (the user's choice is kept)
  bool applied = false;
  std::size_t mmap_threshold_bytes = 0;  ///< blocks up to this size come from the heaps, not mmap
  std::size_t trim_threshold_bytes = 0;  ///< free memory kept at the top of a heap before trimming
  /// One line for the start-up log.
  std::string describe() const;
};

/// Sets glibc's mmap threshold to 16 MiB (a 1920x1080 bgr8 image is 6.2 MB) and its trim threshold
/// to 64 MiB (a thread heap's maximum size: those heaps are never trimmed), process-wide; robotd
/// calls it when a live source is configured. Idempotent; safe with threads running.
AllocatorSetting keep_image_memory();

}  // namespace server::live
