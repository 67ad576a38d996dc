// core/onednn.h: oneDNN's float32 GEMM and its bf16 GEMM with float32 output, as the
// attention kernel and the fused inference take them: the product, in both layouts, into
// strided outputs; a plain refusal (out untouched) for what they do not take.
#include "srpose/core/onednn.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace srpose {
namespace {

torch::Tensor Bf16(int64_t rows, int64_t cols, int seed) {
  torch::manual_seed(seed);
  return torch::randn({rows, cols}).to(torch::kBFloat16);
}

// The exact product (the float64 product of the operands, rounded once to float32).
torch::Tensor Exact(const torch::Tensor& a, const torch::Tensor& b) {
  return torch::mm(a.to(torch::kFloat64), b.to(torch::kFloat64)).to(torch::kFloat32);
}

// out = 0.5 a b into columns [5, 50) of a wider output (the others must stay), then
// += a b^T with a and b read transposed (a^T of a [70, 37] matrix, b from bt); returns out.
torch::Tensor ExpectStridedProducts(const torch::Tensor& a, const torch::Tensor& b,
                                    const torch::Tensor& bt) {
  auto wide = torch::full({37, 60}, 7.0f);
  auto out = wide.narrow(1, 5, 45);
  EXPECT_TRUE(OneDnnGemmInto(out, a, b, 0.5, false));
  EXPECT_LT((out - 0.5 * Exact(a, b)).abs().max().item<double>(), 1e-4);
  EXPECT_TRUE(torch::equal(wide.narrow(1, 0, 5), torch::full({37, 5}, 7.0f)));
  EXPECT_TRUE(torch::equal(wide.narrow(1, 50, 10), torch::full({37, 10}, 7.0f)));
  const auto expected = out.clone() + Exact(a, bt.t());
  const auto at = a.t().contiguous();
  EXPECT_TRUE(OneDnnGemmInto(out, at.t(), bt.t(), 1.0, true));
  EXPECT_LT((out - expected).abs().max().item<double>(), 1e-4);
  return out;
}

TEST(OneDnn, Bf16GemmAccumulatesInFloat32IntoStridedOutputs) {
  if (!HasOneDnnBf16Gemm()) {
    GTEST_SKIP() << "the loaded oneDNN has no dnnl_gemm_bf16bf16f32 that runs on this CPU";
  }
  const auto out = ExpectStridedProducts(Bf16(37, 70, 0), Bf16(70, 45, 1), Bf16(45, 70, 2));
  // Not rounded to bf16: products of bf16 values need more than bf16's 8 bits.
  EXPECT_FALSE(torch::equal(out, out.to(torch::kBFloat16).to(torch::kFloat32)));
}

TEST(OneDnn, SgemmEqualsTheFloat64ProductInBothLayoutsIntoStridedOutputs) {
  if (!HasOneDnnSgemm()) GTEST_SKIP() << "the loaded oneDNN exports no dnnl_sgemm";
  torch::manual_seed(5);
  const auto a = torch::randn({37, 70}), b = torch::randn({70, 45});
  ExpectStridedProducts(a, b, torch::randn({45, 70}));
  // The raw call: c = 2 a b + c on row-major pointers.
  auto c = torch::ones({37, 45});
  OneDnnSgemm('N', 'N', 37, 45, 70, 2.0f, a.data_ptr<float>(), 70, b.data_ptr<float>(), 45, 1.0f,
              c.data_ptr<float>(), 45);
  EXPECT_LT((c - (1 + 2 * Exact(a, b))).abs().max().item<double>(), 2e-4);
}

TEST(OneDnn, SgemmRefusesOtherDtypesAndEmptyOperands) {
  const auto a = torch::randn({8, 16}), b = torch::randn({16, 4});
  auto out = torch::full({8, 4}, 3.0f);
  const auto untouched = out.clone();
  EXPECT_FALSE(OneDnnGemmInto(out, a.to(torch::kFloat64), b.to(torch::kFloat64), 1.0, false));
  EXPECT_FALSE(OneDnnGemmInto(out, a, b.to(torch::kBFloat16), 1.0, false));  // mixed
  auto double_out = out.to(torch::kFloat64);
  EXPECT_FALSE(OneDnnGemmInto(double_out, a, b, 1.0, false));
  auto none = torch::empty({8, 0});
  EXPECT_FALSE(OneDnnGemmInto(none, a, torch::empty({16, 0}), 1.0, false));
  EXPECT_TRUE(torch::equal(out, untouched));
}

TEST(OneDnn, Bf16GemmRefusesWhatItDoesNotTakeAndLeavesTheOutput) {
  const auto a = Bf16(8, 16, 3), b = Bf16(16, 4, 4);
  auto out = torch::full({8, 4}, 3.0f);
  const auto untouched = out.clone();
  EXPECT_FALSE(OneDnnGemmInto(out, a.to(torch::kFloat32), b, 1.0, false));  // float a
  auto bf16_out = out.to(torch::kBFloat16);
  EXPECT_FALSE(OneDnnGemmInto(bf16_out, a, b, 1.0, false));  // bf16 output
  auto strided = torch::zeros({4, 8}).t();                   // columns not contiguous
  EXPECT_FALSE(OneDnnGemmInto(strided, a, b, 1.0, false));
  EXPECT_TRUE(torch::equal(strided, torch::zeros({8, 4})));
  // b's columns every other element: neither stride is 1.
  const auto gathered = torch::zeros({16, 8}, torch::kBFloat16).as_strided({16, 4}, {8, 2});
  EXPECT_FALSE(OneDnnGemmInto(out, a, gathered, 1.0, false));
  EXPECT_TRUE(torch::equal(out, untouched));
  if (!HasOneDnnBf16Gemm()) {
    // Without a GEMM that runs here every product is refused, and callers take their fallback.
    EXPECT_FALSE(OneDnnGemmInto(out, a, b, 1.0, false));
    EXPECT_TRUE(torch::equal(out, untouched));
  }
}

}  // namespace
}  // namespace srpose
