// core/precision.h: the precision names, the bf16 refusal, and autocast scopes that nest and
// restore what they found.
#include "srpose/core/precision.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "srpose/core/config.h"
#include "srpose/core/torch_compat.h"

namespace srpose {
namespace {

TEST(Precision, NamesRoundTripAndUnknownOnesNameTheKey) {
  for (const std::string name : {"fp32", "tf32", "bf16"}) {
    EXPECT_EQ(PrecisionName(ParsePrecision(name, "trainer.precision")), name);
  }
  try {
    ParsePrecision("fp16", "trainer.precision");
    FAIL() << "fp16 accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "trainer.precision");
    EXPECT_NE(std::string(e.what()).find("fp16"), std::string::npos) << e.what();
  }
}

TEST(Precision, Bf16IsRefusedOnACpuWithoutNativeBf16Only) {
  EXPECT_THROW(CheckPrecision(Precision::kBf16, torch::kCPU, "--precision", false), ConfigError);
  EXPECT_NO_THROW(CheckPrecision(Precision::kBf16, torch::kCPU, "--precision", true));
  EXPECT_NO_THROW(CheckPrecision(Precision::kFp32, torch::kCPU, "--precision", false));
  EXPECT_NO_THROW(CheckPrecision(Precision::kTf32, torch::kCPU, "--precision", false));
  try {
    CheckPrecision(Precision::kBf16, torch::kCPU, "trainer.precision", false);
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("AVX512_BF16"), std::string::npos) << e.what();
  }
}

TEST(Precision, Bf16ScopeCastsMatmulsAndRestoresOnExit) {
  const auto a = torch::randn({8, 8}), b = torch::randn({8, 8});
  EXPECT_FALSE(AutocastEnabled(at::kCPU));
  {
    const ScopedAutocast bf16(AutocastState::For(Precision::kBf16, at::kCPU));
    EXPECT_TRUE(AutocastEnabled(at::kCPU));
    EXPECT_FALSE(AutocastEnabled(at::kCUDA));
    EXPECT_EQ(torch::matmul(a, b).scalar_type(), torch::kBFloat16);
    {
      const ScopedAutocast fp32(AutocastState{});  // the parts kept in float32
      EXPECT_EQ(torch::matmul(a, b).scalar_type(), torch::kFloat32);
      EXPECT_TRUE(torch::equal(torch::matmul(a, b), torch::mm(a, b)));
    }
    EXPECT_TRUE(AutocastEnabled(at::kCPU));
    EXPECT_EQ(torch::matmul(a, b).scalar_type(), torch::kBFloat16);
  }
  EXPECT_FALSE(AutocastEnabled(at::kCPU));
  EXPECT_EQ(torch::matmul(a, b).scalar_type(), torch::kFloat32);
}

TEST(Precision, Fp32AndTf32ScopesChangeNothingOnTheCpu) {
  const auto a = torch::randn({8, 8}), b = torch::randn({8, 8});
  for (const Precision p : {Precision::kFp32, Precision::kTf32}) {
    const ScopedAutocast scope(AutocastState::For(p, at::kCPU));
    const ScopedMatmulPrecision matmul(p, torch::kCPU);
    EXPECT_FALSE(AutocastEnabled(at::kCPU));
    EXPECT_TRUE(torch::equal(torch::matmul(a, b), torch::mm(a, b)));
  }
}

// The CUDA switches are flags of LibTorch's global context: settable and readable without a
// GPU. A CUDA scope sets matmuls and convolutions to TF32 (tf32, bf16) or IEEE (fp32) and
// puts back what was there; the CPU scope leaves them alone.
TEST(Precision, CudaScopesSetTf32OrIeeeAndRestoreThePreviousState) {
  const torch::Device cuda(torch::kCUDA, 0);
  const std::string before = CudaFloat32Precision();
  {
    const ScopedMatmulPrecision tf32(Precision::kTf32, cuda);
    EXPECT_EQ(CudaFloat32Precision(), "matmul tf32, conv tf32");
    {
      const ScopedMatmulPrecision fp32(Precision::kFp32, cuda);
      EXPECT_EQ(CudaFloat32Precision(), "matmul ieee, conv ieee");
      const ScopedMatmulPrecision cpu(Precision::kTf32, torch::kCPU);
      EXPECT_EQ(CudaFloat32Precision(), "matmul ieee, conv ieee");
    }
    EXPECT_EQ(CudaFloat32Precision(), "matmul tf32, conv tf32");
    const ScopedMatmulPrecision bf16(Precision::kBf16, cuda);
    EXPECT_EQ(CudaFloat32Precision(), "matmul tf32, conv tf32");
  }
  EXPECT_EQ(CudaFloat32Precision(), before);
}

}  // namespace
}  // namespace srpose
