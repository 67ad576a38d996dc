// The main of every gtest binary: each test starts with torch seeded from its own name
// (testing::TestSeed), whatever ran before it, so tests replay alone or in any order.
#include <gtest/gtest.h>

#include "testing/testing.h"

namespace {

class ReseedEveryTest : public ::testing::EmptyTestEventListener {
  void OnTestStart(const ::testing::TestInfo&) override { srpose::testing::ReseedTorch(); }
};

}  // namespace

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ::testing::UnitTest::GetInstance()->listeners().Append(new ReseedEveryTest);
  return RUN_ALL_TESTS();
}
