// model/feed_forward.h and norm_gelu.h: the feed-forward network's one function equals its
// Sequential in value and in every gradient (float32), stays within bf16's error under CPU
// bf16 autocast, repeats bit for bit on a pool of workers, and leaves the operands it does
// not take to the modules; the LayerNorm + GELU row passes against ATen's ops (rows whose
// width leaves tails on both ISAs, GELU's saturated ends), their bf16 outputs rounded as
// torch rounds. The passes run as AVX-512 or AVX2 + FMA, as the CPU and SRPOSE_CPU_PROFILE
// allow (CI runs both on AVX-512 machines).
#include "srpose/model/feed_forward.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstdint>
#include <memory>
#include <vector>

#include "srpose/core/onednn.h"
#include "srpose/core/precision.h"
#include "srpose/core/runtime.h"
#include "srpose/core/worker_pool.h"
#include "srpose/model/linear.h"
#include "srpose/model/norm_gelu.h"
#include "testing/testing.h"

namespace srpose {
namespace {

namespace nn = torch::nn;

#define SRPOSE_ROW_PASSES_OR_SKIP() \
  if (!HasNormGeluRows()) GTEST_SKIP() << "neither AVX2 + FMA nor AVX-512: the modules run"

// d = 18: 2d = 36 columns leave a tail on 16 and on 8 lanes.
nn::Sequential MakeFfn(int d, double beta_shift = 0) {
  nn::Sequential ffn(nn::Linear(2 * d, 2 * d), nn::LayerNorm(nn::LayerNormOptions({2 * d})),
                     nn::GELU(), nn::Linear(2 * d, d));
  torch::NoGradGuard no_grad;
  auto& norm = *ffn->ptr(1)->as<nn::LayerNormImpl>();
  norm.weight.uniform_(0.5, 2.0);
  norm.bias.uniform_(-1.0, 1.0).add_(beta_shift);
  return ffn;
}

struct Outcome {
  torch::Tensor y;
  std::vector<torch::Tensor> grads;  // x, message, then the parameters in order
};

enum class Path {
  kMine,        // FeedForward
  kSequential,  // the Sequential's forward
  kModules,     // srpose's Linear, a float32 LayerNorm, GELU, srpose's Linear (as before)
};

torch::Tensor ModulesForward(nn::Sequential ffn, const torch::Tensor& x, const torch::Tensor& m) {
  const auto layers = ffn->begin();
  const auto h = Linear(*ffn->ptr<nn::LinearImpl>(0), torch::cat({x, m}, -1));
  const auto g = layers[2].forward(layers[1].forward(h.to(torch::kFloat32)));
  return Linear(*ffn->ptr<nn::LinearImpl>(3), g);
}

// ffn([x, message]) on `path`, and the gradients of a weighted sum of it (every entry its
// own weight).
Outcome Forward(nn::Sequential ffn, const torch::Tensor& x0, const torch::Tensor& m0, Path path,
                const std::shared_ptr<WorkerPool>& workers = nullptr) {
  const auto x = x0.clone().requires_grad_(), m = m0.clone().requires_grad_();
  for (auto& p : ffn->parameters()) p.mutable_grad() = torch::Tensor();
  Outcome r;
  r.y = path == Path::kMine         ? FeedForward(ffn, x, m, workers)
        : path == Path::kSequential ? ffn->forward(torch::cat({x, m}, -1))
                                    : ModulesForward(ffn, x, m);
  const auto weights = torch::linspace(-1, 2, r.y.numel()).view(r.y.sizes());
  (r.y.to(torch::kFloat32) * weights).sum().backward();
  r.grads = {x.grad(), m.grad()};
  for (const auto& p : ffn->parameters()) r.grads.push_back(p.grad());
  return r;
}

double RelDiff(const torch::Tensor& a, const torch::Tensor& b) {
  return testing::MaxAbsDiff(a.to(torch::kFloat32), b.to(torch::kFloat32)) /
         (1 + b.abs().max().item<double>());
}

TEST(FeedForward, OneFunctionEqualsTheSequentialInValueAndGradients) {
  SRPOSE_ROW_PASSES_OR_SKIP();
  if (!HasOneDnnSgemm()) GTEST_SKIP() << "the loaded oneDNN exports no dnnl_sgemm";
  torch::manual_seed(11);
  for (const double shift : {0.0, 6.0, -6.0}) {  // GELU's middle and both saturated ends
    SCOPED_TRACE(::testing::Message() << "beta shift " << shift);
    const auto ffn = MakeFfn(18, shift);
    const auto x = torch::randn({2, 37, 18}), m = torch::randn({2, 37, 18});
    ASSERT_TRUE(FusesFeedForward(ffn, x, m));
    const Outcome mine = Forward(ffn, x, m, Path::kMine),
                  theirs = Forward(ffn, x, m, Path::kSequential);
    EXPECT_LT(RelDiff(mine.y, theirs.y), 1e-5);
    ASSERT_EQ(mine.grads.size(), 8u);
    for (size_t i = 0; i < mine.grads.size(); ++i) {
      ASSERT_TRUE(mine.grads[i].defined()) << i;
      EXPECT_LT(RelDiff(mine.grads[i], theirs.grads[i]), 1e-5) << "gradient " << i;
    }
  }
}

// Under bf16 autocast the products take bf16 operands (the GELU's output rounded once, as
// autocast's cast before the second Linear rounds it); every output and gradient is
// float32 and within twice the error of the modules under the same autocast (srpose's
// Linear, whose float32 output the LayerNorm takes).
TEST(FeedForward, Bf16AutocastStaysWithinTheModulesAutocastError) {
  SRPOSE_BF16_OR_SKIP(CheckPrecision(Precision::kBf16, torch::kCPU, "precision"));
  SRPOSE_ROW_PASSES_OR_SKIP();
  if (!HasOneDnnBf16Gemm()) GTEST_SKIP() << "the loaded oneDNN runs no bf16 GEMM here";
  torch::manual_seed(12);
  const auto ffn = MakeFfn(64);
  const auto x = torch::randn({2, 50, 64}), m = torch::randn({2, 50, 64});
  const Outcome exact = Forward(ffn, x, m, Path::kSequential);
  Outcome mine, theirs;
  {
    const ScopedAutocast bf16(AutocastState::For(Precision::kBf16, at::kCPU));
    ASSERT_TRUE(FusesFeedForward(ffn, x, m));
    mine = Forward(ffn, x, m, Path::kMine);
    theirs = Forward(ffn, x, m, Path::kModules);
  }
  ASSERT_EQ(mine.y.scalar_type(), torch::kFloat32);
  const double error = RelDiff(mine.y, exact.y);
  EXPECT_GT(error, 0) << "the products did not run in bf16";
  EXPECT_LT(error, 2 * RelDiff(theirs.y, exact.y) + 1e-3);
  for (size_t i = 0; i < mine.grads.size(); ++i) {
    ASSERT_EQ(mine.grads[i].scalar_type(), torch::kFloat32) << i;
    EXPECT_LT(RelDiff(mine.grads[i], exact.grads[i]),
              2 * RelDiff(theirs.grads[i], exact.grads[i]) + 1e-3)
        << "gradient " << i;
  }
}

// The columns' sums add up in task order: the same gradients whichever worker ran a task.
TEST(FeedForward, RepeatsBitForBitOnAPoolOfWorkers) {
  SRPOSE_ROW_PASSES_OR_SKIP();
  if (!HasOneDnnSgemm()) GTEST_SKIP() << "the loaded oneDNN exports no dnnl_sgemm";
  torch::manual_seed(13);
  const int threads = Threads();
  SetThreads(2);
  const auto ffn = MakeFfn(32);
  const auto x = torch::randn({3, 300, 32}), m = torch::randn({3, 300, 32});
  const auto pool = std::make_shared<WorkerPool>(2, true);
  const Outcome first = Forward(ffn, x, m, Path::kMine, pool);
  for (int repeat = 0; repeat < 3; ++repeat) {
    const Outcome again = Forward(ffn, x, m, Path::kMine, pool);
    EXPECT_TRUE(torch::equal(again.y, first.y));
    for (size_t i = 0; i < first.grads.size(); ++i) {
      EXPECT_TRUE(torch::equal(again.grads[i], first.grads[i])) << "gradient " << i;
    }
  }
  SetThreads(threads);
}

TEST(FeedForward, OtherOperandsTakeTheModules) {
  torch::manual_seed(14);
  auto ffn = MakeFfn(8);
  const auto x = torch::randn({2, 5, 8}), m = torch::randn({2, 5, 8});
  EXPECT_FALSE(FusesFeedForward(ffn, x.narrow(1, 0, 0), m.narrow(1, 0, 0)));  // no rows
  EXPECT_FALSE(FusesFeedForward(ffn, x, m.narrow(1, 0, 4)));
  EXPECT_FALSE(FusesFeedForward(ffn, x.to(torch::kFloat64), m.to(torch::kFloat64)));
  ffn->to(torch::kFloat64);
  const auto x64 = x.to(torch::kFloat64), m64 = m.to(torch::kFloat64);
  EXPECT_FALSE(FusesFeedForward(ffn, x64, m64));
  EXPECT_TRUE(torch::equal(FeedForward(ffn, x64, m64), ffn->forward(torch::cat({x64, m64}, -1))));
}

// The row passes on a strided block of rows: the values of ATen's layer_norm and gelu, and
// their bf16 copies equal to torch's rounding of the float32 ones.
TEST(NormGelu, RowPassesGiveAtensLayerNormAndGelu) {
  SRPOSE_ROW_PASSES_OR_SKIP();
  torch::manual_seed(15);
  const int64_t rows = 7, width = 37;
  const auto wide = torch::randn({rows, width + 3}) * 3 + 1;
  const auto h = wide.narrow(1, 0, width);
  const auto gamma = torch::rand({width}) + 0.5, beta = torch::randn({width}) * 4;
  NormGeluRows n;
  n.h = h.data_ptr<float>();
  n.ld_h = wide.stride(0);
  n.rows = rows;
  n.width = width;
  n.gamma = gamma.data_ptr<float>();
  n.beta = beta.data_ptr<float>();
  auto y = torch::zeros({rows, width}), mean = torch::zeros({rows}), rstd = torch::zeros({rows});
  NormGeluForward(n, 1e-5f, y.data_ptr<float>(), width, nullptr, 0, mean.data_ptr<float>(),
                  rstd.data_ptr<float>());
  const auto expected = torch::gelu(torch::layer_norm(h, {width}, gamma, beta, 1e-5));
  EXPECT_LT(testing::MaxAbsDiff(y, expected), 2e-6);
  EXPECT_LT(testing::MaxAbsDiff(mean, h.mean(1)), 1e-6);
  const auto var = h.var(1, /*unbiased=*/false);
  EXPECT_LT(testing::MaxAbsDiff(rstd, (var + 1e-5).rsqrt()), 1e-5);
  auto y16 = torch::zeros({rows, width}, torch::kBFloat16);
  NormGeluForward(n, 1e-5f, nullptr, 0, reinterpret_cast<uint16_t*>(y16.data_ptr<at::BFloat16>()),
                  width, mean.data_ptr<float>(), rstd.data_ptr<float>());
  EXPECT_TRUE(torch::equal(y16, y.to(torch::kBFloat16)));

  // Backward against autograd through ATen's ops.
  const auto hg = h.clone().requires_grad_(), gg = gamma.clone().requires_grad_(),
             bg = beta.clone().requires_grad_();
  const auto dy = torch::randn({rows, width});
  torch::gelu(torch::layer_norm(hg, {width}, gg, bg, 1e-5)).backward(dy);
  auto dh = torch::zeros({rows, width}), sums = torch::zeros({3, width});
  NormGeluBackward(n, mean.data_ptr<float>(), rstd.data_ptr<float>(), dy.data_ptr<float>(), width,
                   dh.data_ptr<float>(), width, nullptr, 0, sums[0].data_ptr<float>(),
                   sums[1].data_ptr<float>(), sums[2].data_ptr<float>());
  EXPECT_LT(testing::MaxAbsDiff(dh, hg.grad()), 1e-5);
  EXPECT_LT(testing::MaxAbsDiff(sums[0], gg.grad()), 1e-5);
  EXPECT_LT(testing::MaxAbsDiff(sums[1], bg.grad()), 1e-5);
  EXPECT_LT(testing::MaxAbsDiff(sums[2], hg.grad().sum(0)), 1e-5);
  auto dh16 = torch::zeros({rows, width}, torch::kBFloat16), scratch = torch::zeros({width});
  auto sums16 = torch::zeros({3, width});
  NormGeluBackward(
      n, mean.data_ptr<float>(), rstd.data_ptr<float>(), dy.data_ptr<float>(), width,
      scratch.data_ptr<float>(), 0, reinterpret_cast<uint16_t*>(dh16.data_ptr<at::BFloat16>()),
      width, sums16[0].data_ptr<float>(), sums16[1].data_ptr<float>(), sums16[2].data_ptr<float>());
  EXPECT_TRUE(torch::equal(dh16, dh.to(torch::kBFloat16)));
  EXPECT_TRUE(torch::equal(sums16, sums));
}

// Known values: a row of two entries normalises to (-1, 1) (eps aside), whose GELU is
// (-0.158655, 0.841345) = x Phi(x).
TEST(NormGelu, KnownValues) {
  SRPOSE_ROW_PASSES_OR_SKIP();
  const auto h = torch::tensor({3.0f, 5.0f}).view({1, 2});
  const auto gamma = torch::ones({2}), beta = torch::zeros({2});
  NormGeluRows n{h.data_ptr<float>(), 2, 1, 2, gamma.data_ptr<float>(), beta.data_ptr<float>()};
  auto y = torch::zeros({1, 2}), mean = torch::zeros({1}), rstd = torch::zeros({1});
  NormGeluForward(n, 0.0f, y.data_ptr<float>(), 2, nullptr, 0, mean.data_ptr<float>(),
                  rstd.data_ptr<float>());
  EXPECT_FLOAT_EQ(mean.item<float>(), 4.0f);
  EXPECT_FLOAT_EQ(rstd.item<float>(), 1.0f);
  EXPECT_NEAR(y[0][0].item<float>(), -0.158655254f, 3e-7);
  EXPECT_NEAR(y[0][1].item<float>(), 0.841344746f, 3e-7);
}

}  // namespace
}  // namespace srpose
