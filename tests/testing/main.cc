// The main of every gtest binary: each test starts with torch seeded from its own name
// (testing::TestSeed), whatever ran before it, so tests replay alone or in any order; the
// binary runs under SRPOSE_CPU_PROFILE's caps like srpose itself (core/cpu_profile.h).
#include <gtest/gtest.h>

#include <cstdio>

#include "srpose/core/cpu_profile.h"
#include "testing/testing.h"

namespace {

class ReseedEveryTest : public ::testing::EmptyTestEventListener {
  void OnTestStart(const ::testing::TestInfo&) override { srpose::testing::ReseedTorch(); }
};

}  // namespace

int main(int argc, char** argv) {
  try {
    srpose::EnterProcessEnvironment(argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
  ::testing::InitGoogleTest(&argc, argv);
  ::testing::UnitTest::GetInstance()->listeners().Append(new ReseedEveryTest);
  return RUN_ALL_TESTS();
}
