// Every shipped config resolves (base chains, known keys, valid values).
#include <gtest/gtest.h>

#include <filesystem>

#include "testing/testing.h"

namespace srpose {
namespace {

TEST(ShippedConfigs, AllResolve) {
  int count = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(testing::SourceDir() + "/configs")) {
    if (entry.path().extension() != ".yaml") continue;
    std::string out;
    EXPECT_EQ(testing::RunCommand(testing::SrposeBinary() + " config --config " + entry.path().string(), &out), 0)
        << entry.path() << ": " << out;
    ++count;
  }
  EXPECT_GE(count, 8);
}

}  // namespace
}  // namespace srpose
