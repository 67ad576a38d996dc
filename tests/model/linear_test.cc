// model/linear.h: the dense layers through oneDNN's float32 GEMM give LibTorch's linear,
// values and gradients, for the shapes the model feeds them (3-D tokens, strided views, no
// bias, no rows); operands they do not take go to LibTorch's linear unchanged.
#include "srpose/model/linear.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "srpose/core/onednn.h"
#include "srpose/core/precision.h"

namespace srpose {
namespace {

struct Grads {
  torch::Tensor y, dx, dw, db;
};

// y = f(x, w, b) and the gradients of a weighted sum of y (every entry its own weight).
Grads RunLinear(const torch::Tensor& x0, const torch::Tensor& w0, const torch::Tensor& b0,
                bool mine) {
  const auto x = x0.clone().requires_grad_(), w = w0.clone().requires_grad_();
  const auto b = b0.defined() ? b0.clone().requires_grad_() : b0;
  Grads g;
  g.y = mine ? Linear(x, w, b) : torch::nn::functional::linear(x, w, b);
  const auto weights = torch::linspace(-1, 2, g.y.numel()).view(g.y.sizes());
  (g.y * weights).sum().backward();
  g.dx = x.grad();
  g.dw = w.grad();
  if (b.defined()) g.db = b.grad();
  return g;
}

double MaxDiff(const torch::Tensor& a, const torch::Tensor& b) {
  return (a - b).abs().max().item<double>() / (1 + b.abs().max().item<double>());
}

TEST(Linear, OneDnnEqualsLibTorchsLinearInValueAndGradients) {
  if (!HasOneDnnSgemm()) GTEST_SKIP() << "the loaded oneDNN exports no dnnl_sgemm";
  torch::manual_seed(3);
  const auto w = torch::randn({48, 40}), b = torch::randn({48});
  const auto tokens = torch::randn({3, 70, 40});
  const auto strided = torch::randn({3, 40, 70}).transpose(1, 2);  // not contiguous
  for (const auto& x : {tokens, strided, tokens.narrow(1, 0, 0)}) {
    for (const auto& bias : {b, torch::Tensor()}) {
      EXPECT_EQ(OneDnnLinearOperands(x, w), torch::kFloat32);
      const Grads mine = RunLinear(x, w, bias, true), theirs = RunLinear(x, w, bias, false);
      ASSERT_EQ(mine.y.sizes(), theirs.y.sizes());
      if (x.numel() == 0) {
        EXPECT_EQ(mine.dw.abs().max().item<float>(), 0);  // no rows: no gradient
        continue;
      }
      EXPECT_LT(MaxDiff(mine.y, theirs.y), 1e-6);
      EXPECT_LT(MaxDiff(mine.dx, theirs.dx), 1e-6);
      EXPECT_LT(MaxDiff(mine.dw, theirs.dw), 1e-6);
      ASSERT_EQ(mine.db.defined(), bias.defined());
      if (bias.defined()) {
        EXPECT_LT(MaxDiff(mine.db, theirs.db), 1e-6);
      }
    }
  }
  // A constant input (the descriptors): the weight's gradient alone.
  const auto mine = w.clone().requires_grad_(), theirs = w.clone().requires_grad_();
  Linear(tokens, mine, b).pow(2).sum().backward();
  torch::nn::functional::linear(tokens, theirs, b).pow(2).sum().backward();
  EXPECT_LT(MaxDiff(mine.grad(), theirs.grad()), 1e-6);
}

TEST(Linear, OtherOperandsTakeLibTorchsLinear) {
  torch::manual_seed(4);
  const auto x = torch::randn({5, 8}, torch::kFloat64), w = torch::randn({3, 8}, torch::kFloat64);
  EXPECT_FALSE(OneDnnLinearOperands(x, w));
  EXPECT_TRUE(torch::equal(Linear(x, w, {}), torch::nn::functional::linear(x, w)));
  const ScopedAutocast bf16(AutocastState::For(Precision::kBf16, at::kCPU));
  EXPECT_FALSE(OneDnnLinearOperands(x, w));  // float64 stays float64 under autocast
  EXPECT_TRUE(torch::equal(Linear(x, w, {}), torch::nn::functional::linear(x, w)));
}

// Under CPU bf16 autocast: the products of the bf16-rounded operands, accumulated in float32
// into float32 outputs (no bf16 rounding of y, dW or db); dx in x's dtype.
TEST(Linear, Bf16AutocastTakesOneDnnsBf16GemmIntoFloat32Outputs) {
  if (!HasOneDnnBf16Gemm()) GTEST_SKIP() << "the loaded oneDNN runs no bf16 GEMM here";
  torch::manual_seed(6);
  const auto w0 = torch::randn({48, 40}), b0 = torch::randn({48});
  const auto round = [](const torch::Tensor& t) {
    return t.to(torch::kBFloat16).to(torch::kFloat32);
  };
  for (const auto& x0 : {torch::randn({3, 70, 40}), torch::randn({3, 70, 40}, torch::kBFloat16)}) {
    const auto x = x0.clone().requires_grad_(), w = w0.clone().requires_grad_(),
               b = b0.clone().requires_grad_();
    torch::Tensor y;
    {
      const ScopedAutocast bf16(AutocastState::For(Precision::kBf16, at::kCPU));
      EXPECT_EQ(OneDnnLinearOperands(x, w), torch::kBFloat16);
      y = Linear(x, w, b);
    }
    ASSERT_EQ(y.scalar_type(), torch::kFloat32);
    const auto xr = round(x0.to(torch::kFloat32)), wr = round(w0);
    EXPECT_LT(MaxDiff(y, torch::nn::functional::linear(xr, wr, b0)), 1e-6);
    const auto gy = torch::linspace(-1, 2, y.numel()).view(y.sizes());
    (y * gy).sum().backward();
    ASSERT_EQ(x.grad().scalar_type(), x0.scalar_type());
    const auto dx = torch::matmul(round(gy), wr);
    const double dx_tolerance = x0.scalar_type() == torch::kBFloat16 ? 4e-3 : 1e-6;  // rounded
    EXPECT_LT(MaxDiff(x.grad().to(torch::kFloat32), dx), dx_tolerance);
    const auto dw = torch::matmul(round(gy).reshape({-1, 48}).t(), xr.reshape({-1, 40}));
    EXPECT_LT(MaxDiff(w.grad(), dw), 1e-6);
    EXPECT_LT(MaxDiff(b.grad(), gy.reshape({-1, 48}).sum(0)), 1e-6);
  }
}

TEST(Linear, ShapesThatDoNotFitAreRefusedAsLibTorchRefusesThem) {
  const auto x = torch::randn({4, 6}), w = torch::randn({3, 8});
  EXPECT_FALSE(OneDnnLinearOperands(x, w));
  EXPECT_THROW(Linear(x, w, {}), c10::Error);  // 24 values would fit [3, 8] once reshaped
  EXPECT_THROW(Linear(torch::randn({4, 8}), w, torch::randn({5})), c10::Error);
}

}  // namespace
}  // namespace srpose
