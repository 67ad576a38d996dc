// model/softmax_rows.h: the fused inference's two-pass bf16 softmax against torch's softmax
// (prior, bias, masked keys, strided rows, tails shorter than a vector), and known values;
// the training kernel's tile passes (softmax with its statistics, the weights recomputed
// from them, the score gradients, and their bf16 operands rounded as torch rounds) against
// the same formulas in torch. They run as AVX-512
// or AVX2 + FMA, as the CPU and SRPOSE_CPU_PROFILE allow (CI runs both on AVX-512 machines).
#include "srpose/model/softmax_rows.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstdint>

namespace srpose {
namespace {

struct Result {
  torch::Tensor scores, softmax, weights, inv_sum;
};

// Runs the rows of s [rows, cols] (a view into a wider buffer) with an optional prior and
// bias: the bf16 variant, or (bf16 false) the float32 one, exponentials over the scores.
Result SoftmaxOf(const torch::Tensor& s, const torch::Tensor& prior, const torch::Tensor& bias,
                 bool bf16 = true) {
  const int64_t rows = s.size(0), cols = s.size(1);
  auto wide = torch::zeros({rows, cols + 7});
  auto scores = wide.narrow(1, 3, cols);
  scores.copy_(s);
  auto weights = torch::zeros({rows, cols + 5}, torch::kBFloat16);
  auto inv_sum = torch::zeros({rows});
  const float* p = prior.defined() ? prior.data_ptr<float>() : nullptr;
  const float* b = bias.defined() ? bias.data_ptr<float>() : nullptr;
  const int64_t ld_p = prior.defined() ? prior.stride(0) : 0;
  if (bf16) {
    Bf16SoftmaxRows(scores.data_ptr<float>(), wide.stride(0), p, ld_p, b, rows, cols,
                    reinterpret_cast<uint16_t*>(weights.data_ptr<at::BFloat16>()),
                    weights.stride(0), inv_sum.data_ptr<float>());
  } else {
    SoftmaxRows(scores.data_ptr<float>(), wide.stride(0), p, ld_p, b, rows, cols,
                inv_sum.data_ptr<float>());
  }
  EXPECT_TRUE(torch::equal(wide.narrow(1, 0, 3), torch::zeros({rows, 3})));  // untouched
  EXPECT_TRUE(torch::equal(wide.narrow(1, cols + 3, 4), torch::zeros({rows, 4})));
  EXPECT_TRUE(torch::equal(weights.narrow(1, cols, 5), torch::zeros({rows, 5}, torch::kBFloat16)));
  const auto w = bf16 ? weights.narrow(1, 0, cols).to(torch::kFloat32) : scores;
  return {scores, w * inv_sum.unsqueeze(1), w, inv_sum};
}

uint16_t* Bits(torch::Tensor& bf16) {
  return reinterpret_cast<uint16_t*>(bf16.data_ptr<at::BFloat16>());
}

#define SKIP_WITHOUT_SIMD() \
  if (!HasSoftmaxRows())    \
  GTEST_SKIP() << "neither AVX2 + FMA nor AVX-512: the plain softmax is taken"

TEST(SoftmaxRows, EqualsTorchSoftmaxWithPriorAndMaskToBf16Precision) {
  SKIP_WITHOUT_SIMD();
  torch::manual_seed(0);
  for (const int64_t cols : {5, 16, 1037}) {
    const auto s = torch::randn({9, cols}) * 4;
    const auto prior = torch::rand({9, cols});
    auto bias = torch::zeros({cols});
    bias.narrow(0, 0, (cols + 2) / 3).fill_(-1e30);  // masked keys
    const Result r = SoftmaxOf(s, prior, bias);
    const auto x = s * prior + bias;
    EXPECT_TRUE(torch::equal(r.scores, x)) << cols;  // the scores it read, left in place
    const auto want = torch::softmax(x, 1);
    // bf16 weights: each within half a bf16 step (2^-9 relative) of the exact numerator.
    EXPECT_LT(((r.softmax - want).abs() / want.clamp_min(1e-30)).max().item<double>(), 4e-3)
        << cols;
    EXPECT_TRUE(torch::all(r.softmax.narrow(1, 0, (cols + 2) / 3) == 0).item<bool>()) << cols;
    const auto exact_sum = (x - std::get<0>(x.max(1, true))).exp().sum(1);
    EXPECT_LT((r.inv_sum * exact_sum - 1).abs().max().item<double>(), 1e-6) << cols;
  }
}

TEST(SoftmaxRows, Float32EqualsTorchSoftmaxToItsPrecision) {
  SKIP_WITHOUT_SIMD();
  torch::manual_seed(1);
  for (const int64_t cols : {3, 16, 517}) {
    const auto s = torch::randn({7, cols}) * 4;
    const auto prior = torch::rand({7, cols});
    auto bias = torch::zeros({cols});
    bias.narrow(0, cols - 1, 1).fill_(-1e30);
    const auto x = s * prior + bias;
    const Result r = SoftmaxOf(s, prior, bias, /*bf16=*/false);
    const auto want = torch::softmax(x, 1);
    EXPECT_LT(((r.softmax - want).abs() / want.clamp_min(1e-30)).max().item<double>(), 1e-6)
        << cols;
    EXPECT_EQ(r.softmax[0][cols - 1].item<float>(), 0.0f) << cols;
  }
}

TEST(SoftmaxRows, EqualScoresGiveOnesAndFullyMaskedRowsStayUniform) {
  SKIP_WITHOUT_SIMD();
  const int64_t cols = 37;
  auto s = torch::full({2, cols}, 0.75f);
  s[1].fill_(-1e30);  // every key of row 1 masked (as the bias would leave it)
  const Result r = SoftmaxOf(s, {}, {});
  EXPECT_TRUE(torch::equal(r.weights, torch::ones({2, cols})));
  EXPECT_FLOAT_EQ(r.inv_sum[0].item<float>(), 1.0f / cols);
  EXPECT_FLOAT_EQ(r.inv_sum[1].item<float>(), 1.0f / cols);
}

// A kernel tile of 6 x cols: raw scores in a wider buffer, a prior, keep (masked_fill keys)
// and bias; the masked scores as the kernel defines them.
struct KernelTile {
  torch::Tensor wide, raw, prior, keep, bias, masked;
  ScoreTile tile;
  KernelTile(int64_t cols, bool fill, int seed) {
    torch::manual_seed(seed);
    wide = torch::randn({6, cols + 3}) * 3;
    raw = wide.narrow(1, 1, cols);
    prior = torch::rand({6, cols});
    const auto attend = torch::rand({cols}) > 0.3;
    bias = torch::zeros({cols}).masked_fill_(~attend, -1e30);
    keep = attend.to(torch::kFloat32);
    masked = raw * prior * (fill ? keep : torch::ones({cols})) + bias;
    tile.rows = 6;
    tile.cols = cols;
    tile.raw = raw.data_ptr<float>();
    tile.ld_raw = wide.stride(0);
    tile.prior = prior.data_ptr<float>();
    tile.ld_prior = cols;
    if (fill) tile.keep = keep.data_ptr<float>();
    tile.bias = bias.data_ptr<float>();
  }
};

TEST(SoftmaxRows, KernelTileSoftmaxAndItsStatistics) {
  SKIP_WITHOUT_SIMD();
  for (const int64_t cols : {7, 512, 1030}) {
    for (const bool fill : {false, true}) {
      const KernelTile k(cols, fill, static_cast<int>(cols));
      auto e = torch::zeros({6, cols}), max = torch::zeros({6}), inv_sum = torch::zeros({6});
      TileSoftmax(k.tile, e.data_ptr<float>(), cols, max.data_ptr<float>(),
                  inv_sum.data_ptr<float>());
      EXPECT_TRUE(torch::equal(max, std::get<0>(k.masked.max(1)))) << cols;
      const auto want = torch::softmax(k.masked, 1);
      EXPECT_LT((e * inv_sum.unsqueeze(1) - want).abs().max().item<double>(), 1e-6) << cols;
      // The weights recomputed from the statistics are the softmax again.
      auto p = torch::zeros({6, cols});
      TileWeights(k.tile, max.data_ptr<float>(), inv_sum.data_ptr<float>(), p.data_ptr<float>(),
                  cols);
      EXPECT_LT((p - want).abs().max().item<double>(), 1e-6) << cols;
      EXPECT_TRUE(torch::all(p.masked_select(k.keep.expand({6, cols}) == 0) == 0).item<bool>());
      // bf16 operands: the same weights, rounded to nearest even, from the same pass, and
      // the forward's exponentials into bf16 with the masked scores left in e.
      auto p2 = torch::zeros({6, cols});
      auto p16 = torch::zeros({6, cols + 4}, torch::kBFloat16);
      TileWeights(k.tile, max.data_ptr<float>(), inv_sum.data_ptr<float>(), p2.data_ptr<float>(),
                  cols, Bits(p16), p16.stride(0));
      EXPECT_TRUE(torch::equal(p2, p)) << cols;
      EXPECT_TRUE(torch::equal(p16.narrow(1, 0, cols), p.to(torch::kBFloat16))) << cols;
      EXPECT_TRUE(torch::equal(p16.narrow(1, cols, 4), torch::zeros({6, 4}, torch::kBFloat16)));
      auto scores = torch::zeros({6, cols}), e16 = torch::zeros({6, cols}, torch::kBFloat16);
      TileSoftmax(k.tile, scores.data_ptr<float>(), cols, max.data_ptr<float>(),
                  inv_sum.data_ptr<float>(), Bits(e16), cols);
      EXPECT_TRUE(torch::equal(scores, k.masked)) << cols;
      EXPECT_TRUE(torch::equal(e16, e.to(torch::kBFloat16))) << cols;
    }
  }
}

TEST(SoftmaxRows, KernelScoreGradientsFollowTheChainRule) {
  SKIP_WITHOUT_SIMD();
  const int64_t cols = 77;
  for (const bool fill : {false, true}) {
    const KernelTile k(cols, fill, 3);
    const auto p = torch::softmax(k.masked, 1), d = torch::randn({6});
    const auto dp = torch::randn({6, cols});
    auto g = dp.clone(), dprior = torch::ones({6, cols});
    TileScoreGradients(k.tile, p.data_ptr<float>(), cols, d.data_ptr<float>(), g.data_ptr<float>(),
                       cols, dprior.data_ptr<float>(), cols);
    auto masked_grad = (dp - d.unsqueeze(1)) * p;
    if (fill) masked_grad = masked_grad * k.keep;
    EXPECT_LT((dprior - (1 + masked_grad * k.raw)).abs().max().item<double>(), 1e-5);
    EXPECT_LT((g - masked_grad * k.prior).abs().max().item<double>(), 1e-6);
    // Into a bf16 operand instead: g rounded to nearest even, dp left as it was.
    auto dp_kept = dp.clone(), dprior2 = torch::ones({6, cols});
    auto g16 = torch::zeros({6, cols}, torch::kBFloat16);
    TileScoreGradients(k.tile, p.data_ptr<float>(), cols, d.data_ptr<float>(),
                       dp_kept.data_ptr<float>(), cols, dprior2.data_ptr<float>(), cols, Bits(g16),
                       cols);
    EXPECT_TRUE(torch::equal(dp_kept, dp));
    EXPECT_TRUE(torch::equal(dprior2, dprior));
    EXPECT_TRUE(torch::equal(g16, g.to(torch::kBFloat16)));
  }
}

}  // namespace
}  // namespace srpose
