// The malloc the executables run on (CMake's SRPOSE_TCMALLOC): the one CMake linked, and one
// that keeps freed tensor buffers for the next allocation instead of page-faulting a fresh
// mapping in (what made a training step 1.6x slower under glibc's malloc).
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <torch/torch.h>

#include <filesystem>

#include "srpose/core/runtime.h"

namespace srpose {
namespace {

long MinorFaults() {
  rusage usage{};
  getrusage(RUSAGE_THREAD, &usage);
  return usage.ru_minflt;
}

// Allocates and fills a 64 MiB tensor (16384 pages of 4 KiB); returns the page faults taken.
long FaultsOfOneFill() {
  const long before = MinorFaults();
  {
    auto t = torch::empty({16 << 20}, torch::kFloat32);
    t.fill_(1.0f);
  }
  return MinorFaults() - before;
}

TEST(Malloc, ProcessRunsOnTheLinkedMalloc) {
  const std::string linked = std::string(SRPOSE_LINKED_MALLOC);
  const std::string running = MallocLibrary();
  if (linked.empty()) {
    EXPECT_NE(running.find("libc.so"), std::string::npos) << running;
  } else {
    EXPECT_EQ(running, std::filesystem::canonical(linked).string());
  }
}

TEST(Malloc, FreedLargeBuffersAreReusedWithoutPageFaults) {
  if (std::string(SRPOSE_LINKED_MALLOC).empty()) {
    GTEST_SKIP() << "glibc's malloc: blocks over 32 MiB go back to the kernel when freed";
  }
  const long first = FaultsOfOneFill();
  const long again = FaultsOfOneFill();
  if (first < 1000) GTEST_SKIP() << "the kernel gave huge pages: " << first << " faults";
  EXPECT_LT(again * 8, first) << "first fill " << first << " faults, the second " << again;
}

}  // namespace
}  // namespace srpose
