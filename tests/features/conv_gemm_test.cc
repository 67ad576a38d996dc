// The 3x3 convolutions as BLAS products (features/conv_gemm.h) against LibTorch's
// conv2d + relu (+ max_pool2d), the bordered maps, SuperPoint on either path, and
// detector.cpu_conv's resolution and refusals.
#include "srpose/features/conv_gemm.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "srpose/core/config.h"
#include "srpose/core/cpu_profile.h"
#include "srpose/core/error.h"
#include "srpose/features/options.h"
#include "srpose/features/registry.h"
#include "srpose/features/superpoint.h"
#include "testing/testing.h"

namespace srpose {
namespace {

namespace F = torch::nn::functional;

struct ConvCase {
  int64_t B, C, out, H, W;
  bool pool;
  int64_t pad;  // of the output map
};

torch::Tensor Reference(const torch::Tensor& x, const torch::Tensor& w, const torch::Tensor& b,
                        bool pool) {
  auto y = torch::conv2d(x, w, b, 1, 1).relu_();
  return pool ? F::max_pool2d(y, F::MaxPool2dFuncOptions(2)) : y;
}

torch::Tensor RunGemm(const torch::Tensor& x, const torch::Tensor& w, const torch::Tensor& b,
                      bool pool, int64_t pad, WorkerPool* workers) {
  const auto in = features::BorderedMap(x);
  const auto out =
      features::NewMap(in.B, pool ? in.H / 2 : in.H, pool ? in.W / 2 : in.W, w.size(0), pad);
  features::Conv3x3Relu(in, features::PackConv3x3(w, b), pool, out, workers);
  return features::AsNchw(out);
}

// Products of up to 9 * 128 terms: float32 rounding, relative to the outputs' scale.
TEST(ConvGemm, EqualsLibTorchsConvolutionReluAndPool) {
  if (!features::HasGemmConvolutions()) {
    GTEST_SKIP() << "this LibTorch's oneDNN exports no dnnl_sgemm: LibTorch's convolutions only";
  }
  WorkerPool workers(2, true);
  const ConvCase cases[] = {
      {1, 1, 64, 48, 64, false, 1},   // narrow input: the patch path
      {2, 3, 16, 17, 23, true, 0},    // odd sizes: the last row and column pool into nothing
      {1, 16, 32, 5, 700, false, 0},  // one pixel row per band
      {2, 64, 64, 40, 50, true, 1},   // several bands, both images
      {1, 128, 256, 9, 11, false, 0},
      {1, 64, 8, 1, 1, false, 1},  // one pixel: every tap but the centre reads the border
  };
  torch::manual_seed(3);
  for (const ConvCase& k : cases) {
    const auto x = torch::randn({k.B, k.C, k.H, k.W});
    const auto w = torch::randn({k.out, k.C, 3, 3}) / std::sqrt(9.0 * k.C);
    const auto b = torch::randn({k.out}) * 0.1;
    const auto want = Reference(x, w, b, k.pool);
    for (WorkerPool* pool : {static_cast<WorkerPool*>(nullptr), &workers}) {
      const auto got = RunGemm(x, w, b, k.pool, k.pad, pool);
      ASSERT_EQ(got.sizes(), want.sizes()) << k.C << "->" << k.out;
      EXPECT_LT(testing::MaxAbsDiff(got, want), 1e-5 * (1 + want.abs().max().item<double>()))
          << k.C << "->" << k.out << " " << k.H << "x" << k.W;
      EXPECT_TRUE(got.is_contiguous(torch::MemoryFormat::ChannelsLast));
    }
  }
}

// Each band is computed whole by one worker: the worker count cannot change a value.
TEST(ConvGemm, OneAndTwoWorkersGiveIdenticalMaps) {
  if (!features::HasGemmConvolutions()) {
    GTEST_SKIP() << "this LibTorch's oneDNN exports no dnnl_sgemm: LibTorch's convolutions only";
  }
  WorkerPool one(1, true), two(2, true);
  torch::manual_seed(4);
  const auto x = torch::randn({2, 64, 37, 90});
  const auto w = torch::randn({64, 64, 3, 3}) / 24;
  const auto b = torch::randn({64});
  EXPECT_TRUE(torch::equal(RunGemm(x, w, b, true, 1, &one), RunGemm(x, w, b, true, 1, &two)));
}

TEST(ConvGemm, BorderedMapsRoundTripWithZeroBorders) {
  const auto x = torch::randn({2, 5, 7, 9});
  const auto m = features::BorderedMap(x);
  EXPECT_EQ(m.pad, 1);
  EXPECT_TRUE(torch::equal(features::AsNchw(m), x));
  const auto image = m.data[1].view({-1, 5});  // pixels of image 1, the tail's two included
  const auto padded = image.narrow(0, 0, 9 * 11).view({9, 11, 5});
  EXPECT_EQ(padded.select(0, 0).abs().sum().item<double>(), 0);
  EXPECT_EQ(padded.select(0, 8).abs().sum().item<double>(), 0);
  EXPECT_EQ(padded.select(1, 0).abs().sum().item<double>(), 0);
  EXPECT_EQ(padded.select(1, 10).abs().sum().item<double>(), 0);
  EXPECT_EQ(image.narrow(0, 99, 2).abs().sum().item<double>(), 0);
  const auto flat = features::NewMap(1, 3, 4, 2, 0);
  EXPECT_EQ(flat.ImageFloats(), 3 * 4 * 2);
}

TEST(ConvGemm, RefusesMapsAndWeightsThatDoNotFit) {
  const auto in = features::BorderedMap(torch::randn({1, 8, 6, 6}));
  const auto w = features::PackConv3x3(torch::randn({4, 8, 3, 3}), torch::zeros({4}));
  EXPECT_THROW(features::Conv3x3Relu(in, w, false, features::NewMap(1, 3, 3, 4, 0), nullptr),
               Error);  // the size of a pooled map, unpooled
  EXPECT_THROW(features::Conv3x3Relu(in, w, false, features::NewMap(1, 6, 6, 5, 0), nullptr),
               Error);  // channels
  const auto flat = features::NewMap(1, 6, 6, 8, 0);
  EXPECT_THROW(features::Conv3x3Relu(flat, w, false, features::NewMap(1, 6, 6, 4, 0), nullptr),
               Error);  // no border to read
  EXPECT_THROW(features::PackConv3x3(torch::randn({4, 8, 1, 1}), torch::zeros({4})), Error);
  EXPECT_THROW(features::BorderedMap(torch::randn({8, 6, 6})), Error);
}

// The whole network either way; with autograd on, the switch changes nothing (LibTorch's
// convolutions run), so the trainable detector's graph is untouched.
TEST(ConvGemm, SuperPointGivesTheSameMapsOnBothPaths) {
  if (!features::HasGemmConvolutions()) {
    GTEST_SKIP() << "this LibTorch's oneDNN exports no dnnl_sgemm: LibTorch's convolutions only";
  }
  SuperPointNet net;
  superpoint::LoadWeights(*net, DetectorNamed("superpoint").random_weights(DetectorOptions()));
  torch::manual_seed(5);
  const auto image = torch::rand({2, 1, 64, 80});
  torch::Tensor scores[2], maps[2];
  for (int gemm = 0; gemm < 2; ++gemm) {
    torch::NoGradGuard no_grad;
    net->UseGemmConvolutions(gemm == 1);
    std::tie(scores[gemm], maps[gemm]) = net->forward(image);
  }
  // Probabilities and unit descriptors after 12 layers of float32 sums.
  EXPECT_LT(testing::MaxAbsDiff(scores[0], scores[1]), 1e-5);
  EXPECT_LT(testing::MaxAbsDiff(maps[0], maps[1]), 1e-5);
  std::printf("gemm against libtorch: scores %.3g, descriptors %.3g\n",
              testing::MaxAbsDiff(scores[0], scores[1]), testing::MaxAbsDiff(maps[0], maps[1]));
  net->UseGemmConvolutions(true);
  const auto [with_grad, unused] = net->forward(image);
  EXPECT_TRUE(with_grad.requires_grad());
  net->UseGemmConvolutions(false);
  EXPECT_TRUE(torch::equal(with_grad, net->forward(image).first));
}

TEST(ConvGemm, CpuConvResolvesByClassAndIsRecordedInTheFingerprint) {
  DetectorOptions o;
  EXPECT_EQ(o.cpu_conv, "auto");
  const bool gemm = features::HasGemmConvolutions();
  EXPECT_EQ(o.GemmConvolutions(), gemm && !CpuProfileAllowsAvx512());
  o.cpu_conv = "gemm";
  EXPECT_EQ(o.GemmConvolutions(), gemm);
  // Without dnnl_sgemm (PyPI's LibTorch 2.11) gemm is refused naming it, and the fingerprint
  // records the kernels that run.
  EXPECT_NE(o.Fingerprint().find(gemm ? "cpu_conv: gemm" : "cpu_conv: libtorch"), std::string::npos)
      << o.Fingerprint();
  if (!gemm) {
    try {
      o.Check();
      ADD_FAILURE() << "cpu_conv gemm accepted without dnnl_sgemm";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("dnnl_sgemm"), std::string::npos) << e.what();
    }
  }
  o.cpu_conv = "libtorch";
  EXPECT_FALSE(o.GemmConvolutions());
  EXPECT_NE(o.Fingerprint().find("cpu_conv: libtorch"), std::string::npos);
  o.cpu_conv = "gemm";
  o.device = "cuda";
  EXPECT_FALSE(o.GemmConvolutions());  // a CPU path only
  o.device.clear();
  o.name = "sift";
  try {
    o.Check();
    ADD_FAILURE() << "cpu_conv gemm accepted for sift";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("cpu_conv"), std::string::npos) << e.what();
  }
  o.cpu_conv = "auto";
  EXPECT_NO_THROW(o.Check());
  EXPECT_FALSE(o.GemmConvolutions());
  EXPECT_TRUE(DetectorNamed("superpoint").gemm_convolutions);
}

// The avx2 profile makes auto pick the products on any machine, as on an AVX2-only CPU
// (where the LibTorch exports dnnl_sgemm).
TEST(ConvGemm, TheAvx2ProfileSelectsTheProducts) {
  const char* before = std::getenv("SRPOSE_CPU_PROFILE");
  const std::string saved = before ? before : "";
  ::setenv("SRPOSE_CPU_PROFILE", "avx2", 1);
  EXPECT_FALSE(CpuProfileAllowsAvx512());
  EXPECT_EQ(DetectorOptions().GemmConvolutions(), features::HasGemmConvolutions());
  if (before) {
    ::setenv("SRPOSE_CPU_PROFILE", saved.c_str(), 1);
  } else {
    ::unsetenv("SRPOSE_CPU_PROFILE");
  }
}

}  // namespace
}  // namespace srpose
