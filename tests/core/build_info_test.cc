// What `srpose --version` and `bench --json` report about the build: read from the LibTorch
// that is loaded, and agreeing with what CMake linked.
#include "srpose/core/build_info.h"

#include <gtest/gtest.h>
#include <torch/cuda.h>
#include <torch/version.h>

#include <regex>

namespace srpose {
namespace {

TEST(BuildInfo, NamesTheLibTorchItWasCompiledAndRunsWith) {
  const BuildInfo info = ReadBuildInfo();
  EXPECT_TRUE(std::regex_match(info.srpose_version, std::regex(R"(\d+\.\d+\.\d+)")))
      << info.srpose_version;
  EXPECT_EQ(info.libtorch_version, TORCH_VERSION);
  // The loaded library's own record of its version: the headers and the library agree.
  EXPECT_EQ(BuildSetting("TORCH_VERSION").rfind(TORCH_VERSION, 0), 0u)
      << BuildSetting("TORCH_VERSION");
  EXPECT_FALSE(info.blas.empty());
}

TEST(BuildInfo, CudaCompiledMatchesTheLinkedLibTorch) {
  const BuildInfo info = ReadBuildInfo();
  EXPECT_EQ(info.cuda_compiled, SRPOSE_EXPECT_CUDA != 0);
  EXPECT_EQ(info.cuda_version.empty(), !info.cuda_compiled) << info.cuda_version;
  EXPECT_EQ(VisibleGpus().size(), torch::cuda::device_count());
}

TEST(BuildInfo, AbsentSettingIsEmpty) {
  EXPECT_EQ(BuildSetting("NO_SUCH_SETTING"), "");
  EXPECT_TRUE(BuildSetting("USE_CUDA") == "ON" || BuildSetting("USE_CUDA") == "OFF");
}

TEST(BuildInfo, FormatsOneLinePerFactAndPerGpu) {
  BuildInfo info;
  info.srpose_version = "1.2.3";
  info.libtorch_version = "2.11.0";
  info.cuda_compiled = true;
  info.cuda_version = "13.0";
  info.blas = "mkl";
  const std::string out = FormatBuildInfo(
      info, {"cuda:0 A, 79.2 GiB, sm_90", "cuda:1 B, 79.2 GiB, sm_90"}, "/lib/x.so", "/lib/m.so");
  EXPECT_EQ(out,
            "srpose 1.2.3\nlibtorch 2.11.0\ncuda: compiled in (CUDA 13.0)\ngpus: 2\n"
            "  cuda:0 A, 79.2 GiB, sm_90\n  cuda:1 B, 79.2 GiB, sm_90\nblas: mkl (sgemm_ from "
            "/lib/x.so)\nmalloc: /lib/m.so\n");
  info.cuda_compiled = false;
  info.cuda_version.clear();
  EXPECT_EQ(FormatBuildInfo(info, {}, "built-in", "/lib/libc.so.6"),
            "srpose 1.2.3\nlibtorch 2.11.0\ncuda: not compiled in\ngpus: none visible\n"
            "blas: mkl (sgemm_ from built-in)\nmalloc: /lib/libc.so.6\n");
}

}  // namespace
}  // namespace srpose
