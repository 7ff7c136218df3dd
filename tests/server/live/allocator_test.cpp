// keep_image_memory: image-sized blocks freed and allocated again in a thread (as Cyclone's
// receive thread does for every frame) keep their pages instead of faulting them back in. Counted
// in page faults (getrusage), not in time. Each case runs in a forked child, so that the setting,
// which is process-wide, does not leak into the other tests.

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "server/live/allocator.hpp"

namespace server::live {
namespace {

constexpr int kBlocks = 5;
constexpr std::size_t kBlockBytes = std::size_t{1} << 20;
constexpr int kRounds = 20;

// Minor page faults of a thread that allocates kBlocks blocks of 1 MiB, writes them, frees them,
// kRounds times; the first two rounds (the heap growing) are not counted.
long faults_of_image_rounds() {
  long faults = 0;
  std::thread t([&faults] {
    long start = 0;
    for (int round = 0; round < kRounds; ++round) {
      if (round == 2) {
        rusage u{};
        getrusage(RUSAGE_THREAD, &u);
        start = u.ru_minflt;
      }
      std::vector<void*> blocks;
      for (int b = 0; b < kBlocks; ++b) {
        void* p = std::malloc(kBlockBytes);
        std::memset(p, round + b, kBlockBytes);
        blocks.push_back(p);
      }
      for (void* p : blocks) std::free(p);
    }
    rusage u{};
    getrusage(RUSAGE_THREAD, &u);
    faults = u.ru_minflt - start;
  });
  t.join();
  return faults;
}

// The faults of faults_of_image_rounds in a child process, with or without the setting; -1 when
// the child failed.
long faults_in_child(bool keep) {
  int fd[2];
  if (pipe(fd) != 0) return -1;
  const pid_t child = fork();
  if (child == 0) {
    close(fd[0]);
    long n = -2;
    if (!keep || keep_image_memory().applied) n = faults_of_image_rounds();
    const bool ok = write(fd[1], &n, sizeof n) == static_cast<ssize_t>(sizeof n);
    _exit(ok ? 0 : 1);
  }
  close(fd[1]);
  long n = -1;
  if (read(fd[0], &n, sizeof n) != static_cast<ssize_t>(sizeof n)) n = -1;
  close(fd[0]);
  int status = 0;
  waitpid(child, &status, 0);
  return n;
}

constexpr long kPagesPerRound = kBlocks * static_cast<long>(kBlockBytes / 4096);

// glibc's malloc as configured by default: not under a sanitizer's allocator, nor with the
// user's own malloc tunables.
bool glibc_malloc_defaults() {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__) || !defined(__GLIBC__)
  return false;
#else
  const char* t = std::getenv("GLIBC_TUNABLES");
  return !(t && std::strstr(t, "glibc.malloc."));
#endif
}

TEST(KeepImageMemory, BlocksFreedAndAllocatedAgainKeepTheirPages) {
  if (!glibc_malloc_defaults()) GTEST_SKIP() << "not glibc's malloc with its defaults";
  const long faults = faults_in_child(true);
  ASSERT_GE(faults, 0) << "the setting was not applied (GLIBC_TUNABLES set?) or the child failed";
  // 18 counted rounds would fault 18 * 1280 pages without the setting; a few stray pages allowed.
  EXPECT_LT(faults, kPagesPerRound) << faults << " faults: the freed blocks were given back to the kernel";
}

// The control: glibc's defaults do trim these blocks, i.e. the case above can fail. If this one
// fails, glibc no longer behaves as bench/RESULTS.md describes and the setting may be unneeded.
TEST(KeepImageMemory, WithoutItGlibcFaultsThePagesBackInEveryRound) {
  if (!glibc_malloc_defaults()) GTEST_SKIP() << "not glibc's malloc with its defaults";
  const long faults = faults_in_child(false);
  ASSERT_GE(faults, 0);
  EXPECT_GT(faults, (kRounds - 2) * kPagesPerRound / 2) << faults << " faults";
}

TEST(KeepImageMemory, DescribesItself) {
  AllocatorSetting s;
  EXPECT_NE(s.describe().find("defaults"), std::string::npos);
  s.applied = true;
  s.mmap_threshold_bytes = std::size_t{16} << 20;
  s.trim_threshold_bytes = std::size_t{64} << 20;
  EXPECT_NE(s.describe().find("16 MiB"), std::string::npos);
  EXPECT_NE(s.describe().find("64 MiB"), std::string::npos);
}

}  // namespace
}  // namespace server::live
