// SRPOSE_CPU_PROFILE: one machine runs as a lesser CPU class, every library capped.
#include "srpose/core/cpu_profile.h"

#include <gtest/gtest.h>

#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "srpose/core/config.h"
#include "srpose/features/conv_gemm.h"
#include "testing/testing.h"

namespace srpose {
namespace {

// `srpose bench --json` under a profile (with oneDNN's verbose lines in *out).
nlohmann::json BenchUnder(const std::string& profile, const std::string& flags, std::string* out) {
  const int status = testing::RunCommand("SRPOSE_CPU_PROFILE=" + profile + " ONEDNN_VERBOSE=1 " +
                                             testing::SrposeBinary() + " bench --json --runs 1 " +
                                             "--warmup 0 " + flags,
                                         out);
  EXPECT_EQ(status, 0) << *out;
  const size_t json = out->rfind("\n{");
  return nlohmann::json::parse(json == std::string::npos ? *out : out->substr(json + 1));
}

bool CpuHas(const nlohmann::json& cpu, const std::string& feature) {
  for (const auto& f : cpu["isa"]) {
    if (f == feature) return true;
  }
  return false;
}

TEST(CpuProfile, NamesParseAndBadValuesAreRefusedByName) {
  for (const char* name : {"native", "avx512", "avx2"}) {
    EXPECT_EQ(CpuProfileName(ParseCpuProfile(name, "k")), name);
  }
  EXPECT_THROW(ParseCpuProfile("avx3", "k"), ConfigError);
  std::string out;
  EXPECT_EQ(testing::RunCommand("SRPOSE_CPU_PROFILE=avx3 " + testing::SrposeBinary() + " --version",
                                &out),
            2);
  EXPECT_EQ(out,
            "srpose: error: SRPOSE_CPU_PROFILE: must be native, avx512 or avx2 (got 'avx3')\n");
}

TEST(CpuProfile, CapsEveryLibraryAtItsClass) {
  EXPECT_TRUE(CpuProfileEnvironment(CpuProfile::kNative).empty());
  std::map<std::string, std::string> avx2;
  for (const auto& [name, value] : CpuProfileEnvironment(CpuProfile::kAvx2)) avx2[name] = value;
  EXPECT_EQ(avx2.at("ATEN_CPU_CAPABILITY"), "avx2");
  EXPECT_EQ(avx2.at("ONEDNN_MAX_CPU_ISA"), "AVX2");
  EXPECT_EQ(avx2.at("OPENBLAS_CORETYPE"), "Haswell");
}

// Under avx2 (on an AVX-512 or AMX machine as on an AVX2 one) each library reports the capped
// ISA, oneDNN's own verbose line names it, the bf16 gate refuses and SuperPoint's
// convolutions are the products (detector.cpu_conv auto) where the LibTorch has them.
TEST(CpuProfile, Avx2ReachesATenOneDnnOpenBlasOpenCvAndTheBf16Gate) {
  std::string out;
  const auto j = BenchUnder("avx2", "--what superpoint --keypoints 64", &out);
  const auto& cpu = j["cpu"];
  EXPECT_EQ(cpu["profile"], "avx2");
  EXPECT_EQ(cpu["aten"], "avx2");
  EXPECT_FALSE(cpu["native_bf16"].get<bool>());
  // srpose's own kernel choice follows the profile (where the LibTorch exports dnnl_sgemm;
  // PyPI's 2.11, the CUDA build's, does not).
  EXPECT_EQ(j["cpu_conv"], features::HasGemmConvolutions() ? "gemm" : "libtorch");
  EXPECT_EQ(cpu["caps"]["ONEDNN_MAX_CPU_ISA"], "AVX2");
  if (!cpu["onednn"].get<std::string>().empty()) {    // oneDNN loaded as its own library
    EXPECT_EQ(cpu["onednn"], "cpu_isa_avx2") << out;  // dnnl_cpu_isa2str's name
  }
  EXPECT_NE(out.find(",isa:Intel AVX2"), std::string::npos) << "no capped oneDNN line: " << out;
  if (!cpu["openblas"].get<std::string>().empty()) {
    EXPECT_EQ(cpu["openblas"], "Haswell");
  }
  for (const auto& f : cpu["opencv"]) {
    EXPECT_EQ(f.get<std::string>().rfind("AVX512", 0), std::string::npos) << f;
  }
  EXPECT_EQ(testing::RunCommand("SRPOSE_CPU_PROFILE=avx2 " + testing::SrposeBinary() +
                                    " bench --what regressor --keypoints 32 --layers 1 --runs 1 "
                                    "--precision bf16",
                                &out),
            1);
  EXPECT_NE(out.find("--precision: bf16 needs a CPU with AVX512_BF16 (SRPOSE_CPU_PROFILE=avx2 "
                     "runs as a CPU without it); use fp32 here"),
            std::string::npos)
      << out;
}

// avx512 caps an AVX-512 BF16 / AMX machine at Skylake-SP's class; a CPU without AVX-512
// refuses it (OpenBLAS would run AVX-512 kernels there) with one line.
TEST(CpuProfile, Avx512CapsOrIsRefusedWhereTheCpuLacksIt) {
  std::string out;
  const auto native = BenchUnder("native", "--what sgemm --size 64", &out)["cpu"];
  EXPECT_EQ(native["profile"], "native");
  EXPECT_TRUE(native["caps"].empty());
  if (!CpuHas(native, "avx512bw")) {
    EXPECT_EQ(testing::RunCommand(
                  "SRPOSE_CPU_PROFILE=avx512 " + testing::SrposeBinary() + " --version", &out),
              2);
    EXPECT_NE(out.find("SRPOSE_CPU_PROFILE=avx512: this CPU ("), std::string::npos) << out;
    GTEST_SKIP() << "this CPU has no AVX-512: the avx512 profile is refused (tested)";
  }
  const auto j = BenchUnder("avx512", "--what superpoint --keypoints 64", &out);
  const auto& cpu = j["cpu"];
  EXPECT_EQ(j["cpu_conv"], "libtorch");  // oneDNN's convolutions on the AVX-512 classes
  EXPECT_EQ(cpu["aten"], "avx512");
  EXPECT_FALSE(cpu["native_bf16"].get<bool>());
  if (!cpu["openblas"].get<std::string>().empty()) {
    EXPECT_EQ(cpu["openblas"], "SkylakeX");
  }
  EXPECT_NE(out.find(",isa:Intel AVX-512"), std::string::npos) << out;
  EXPECT_EQ(out.find("AMX"), std::string::npos) << out;
}

}  // namespace
}  // namespace srpose
