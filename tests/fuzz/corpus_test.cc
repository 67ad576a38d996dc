// Replays every fuzz corpus and regression input (tests/fuzz/{corpus,regressions}/<target>/)
// through the same entry points as the libFuzzer binaries: each must be parsed or refused
// with srpose::Error, never crash or throw anything else.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "fuzz/fuzz_targets.h"
#include "testing/testing.h"

namespace srpose {
namespace {

namespace fs = std::filesystem;

std::vector<fs::path> Inputs(const std::string& kind, const std::string& target) {
  std::vector<fs::path> files;
  const fs::path dir = fs::path(testing::SourceDir()) / "tests/fuzz" / kind / target;
  if (!fs::is_directory(dir)) return files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_regular_file()) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

class FuzzCorpus : public ::testing::TestWithParam<std::string> {};

TEST_P(FuzzCorpus, EveryInputIsParsedOrRefusedWithAnSrposeError) {
  const auto entry = fuzz::Targets().at(GetParam());
  const auto seeds = Inputs("corpus", GetParam());
  // Every target has seeds, and at least one of them is accepted: the corpus is valid input.
  ASSERT_FALSE(seeds.empty()) << "no seeds in tests/fuzz/corpus/" << GetParam();
  int accepted = 0;
  auto files = seeds;
  for (const auto& f : Inputs("regressions", GetParam())) files.push_back(f);
  for (const auto& file : files) {
    std::ifstream in(file, std::ios::binary);
    const std::string bytes(std::istreambuf_iterator<char>(in), {});
    const auto* data = reinterpret_cast<const uint8_t*>(bytes.data());
    try {
      accepted += fuzz::Accepts(entry, data, bytes.size());
    } catch (const std::exception& e) {
      ADD_FAILURE() << file << ": not an srpose error: " << e.what();
    }
  }
  EXPECT_GT(accepted, 0) << "no input of tests/fuzz/corpus/" << GetParam() << " parses";
}

std::vector<std::string> TargetNames() {
  std::vector<std::string> names;
  for (const auto& item : fuzz::Targets()) names.push_back(item.first);
  return names;
}

INSTANTIATE_TEST_SUITE_P(Targets, FuzzCorpus, ::testing::ValuesIn(TargetNames()),
                         [](const auto& info) { return info.param; });

}  // namespace
}  // namespace srpose
