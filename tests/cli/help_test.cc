// `srpose --help` lists the commands and `srpose COMMAND --help` answers for each of them.
#include <gtest/gtest.h>
#include <torch/version.h>

#include <sstream>

#include "srpose/core/build_info.h"
#include "srpose/core/runtime.h"
#include "testing/testing.h"

namespace srpose {
namespace {

// The command names listed by `srpose --help` (lines "  name  description").
std::vector<std::string> ListedCommands() {
  std::string out;
  EXPECT_EQ(testing::RunCommand(testing::SrposeBinary() + " --help", &out), 0) << out;
  std::vector<std::string> names;
  std::istringstream lines(out);
  for (std::string line; std::getline(lines, line);) {
    // Command lines are indented by two spaces; usage continuations by more.
    if (line.rfind("  ", 0) != 0 || line.size() < 3 || line[2] == ' ') continue;
    std::istringstream words(line);
    std::string name;
    words >> name;
    names.push_back(name);
  }
  return names;
}

TEST(Help, EveryCommandAnswersHelpOnStdoutWithExitZero) {
  const auto commands = ListedCommands();
  ASSERT_GE(commands.size(), 8u);
  for (const auto& name : commands) {
    for (const std::string flag : {"--help", "-h"}) {
      std::string out;
      const std::string command = testing::SrposeBinary() + " " + name + " " + flag;
      // stderr dropped: the help must be on stdout.
      EXPECT_EQ(testing::RunCommand("{ " + command + " 2>/dev/null; }", &out), 0)
          << command << ": " << out;
      EXPECT_NE(out.find("usage: srpose " + name), std::string::npos) << command << ": " << out;
      EXPECT_EQ(out.find("srpose: error"), std::string::npos) << command << ": " << out;
    }
  }
}

TEST(Help, FlagListNamesTheCommandsFlags) {
  std::string out;
  ASSERT_EQ(testing::RunCommand(testing::SrposeBinary() + " train --help", &out), 0) << out;
  for (const char* flag : {"--config", "--set", "--init", "--resume", "--out", "--nproc"}) {
    EXPECT_NE(out.find(flag), std::string::npos) << flag << " missing from: " << out;
  }
}

TEST(Help, UnknownFlagIsStillAUsageError) {
  std::string out;
  EXPECT_EQ(testing::RunCommand(testing::SrposeBinary() + " eval --helpme", &out), 2) << out;
  EXPECT_NE(out.find("unknown flag --helpme"), std::string::npos) << out;
}

// `srpose --version`: what the binary was built with, on stdout, exit 0; the same facts
// the library reports in this process (same LibTorch, same BLAS resolution).
TEST(Help, VersionNamesSrposeLibTorchCudaGpusAndBlas) {
  std::string out;
  ASSERT_EQ(testing::RunCommand("{ " + testing::SrposeBinary() + " --version 2>/dev/null; }", &out),
            0)
      << out;
  const BuildInfo info = ReadBuildInfo();
  EXPECT_EQ(out, FormatBuildInfo(info, VisibleGpus(), BlasLibrary(), MallocLibrary()));
  EXPECT_EQ(
      out.rfind("srpose " + info.srpose_version + "\nlibtorch " + TORCH_VERSION + "\ncuda: ", 0),
      0u)
      << out;
  EXPECT_NE(out.find(info.cuda_compiled ? "cuda: compiled in (CUDA " : "cuda: not compiled in"),
            std::string::npos)
      << out;
  EXPECT_NE(out.find("\ngpus: "), std::string::npos) << out;
  EXPECT_NE(out.find("\nblas: " + info.blas + " (sgemm_ from "), std::string::npos) << out;
}

}  // namespace
}  // namespace srpose
