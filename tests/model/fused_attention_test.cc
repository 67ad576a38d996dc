// The fused CPU attention kernel (model/fused_attention.h): its forward and gradients equal
// those of the plain autograd ops, for self- and cross-attention shapes, several key blocks,
// masks of both kinds, the prior and its gradient; the whole model's gradients equal the
// plain path's; the worker count changes no bit; OpenBLAS's process-wide thread count stays
// as other threads set it; bad operands are refused.
#include "srpose/model/fused_attention.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <atomic>
#include <exception>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "model/model_testing.h"
#include "srpose/core/error.h"
#include "srpose/core/onednn.h"
#include "srpose/core/precision.h"
#include "srpose/core/runtime.h"
#include "srpose/model/fused_inference.h"
#include "srpose/model/softmax_rows.h"
#include "srpose/model/srpose_model.h"
#include "testing/testing.h"

namespace srpose {
namespace {

// softmax(mask(scale q k^T * prior)) v by stock ops, the [B, H, Lq, Lk] way.
torch::Tensor Reference(const AttentionProblem& p) {
  auto scores = torch::matmul(p.q, p.k.transpose(-2, -1)) * p.scale;
  if (p.prior.defined()) scores = scores * p.prior.unsqueeze(1);
  if (p.key_mask.defined()) {
    const auto keep = p.key_mask.view({p.q.size(0), 1, 1, p.k.size(2)});
    const auto bias = torch::zeros(keep.sizes(), scores.options()).masked_fill(~keep, -1e30);
    scores = p.mask_mode == KeyMask::kFill ? scores.masked_fill(~keep, -1e30) : scores + bias;
  }
  return torch::matmul(torch::softmax(scores, -1), p.v);
}

struct Case {
  int64_t B, H, Lq, Lk, dh;
  bool prior, mask;
  KeyMask mode;
};

struct Leaves {
  torch::Tensor q, k, v, prior;
};

Leaves MakeLeaves(const Case& c, torch::ScalarType dtype, uint64_t seed) {
  auto g = torch::make_generator<torch::CPUGeneratorImpl>(seed);
  const auto opt = torch::TensorOptions().dtype(dtype);
  Leaves l;
  l.q = torch::randn({c.B, c.H, c.Lq, c.dh}, g, opt).requires_grad_(true);
  l.k = torch::randn({c.B, c.H, c.Lk, c.dh}, g, opt).requires_grad_(true);
  l.v = torch::randn({c.B, c.H, c.Lk, c.dh}, g, opt).requires_grad_(true);
  // Scores of a few units, as the trained model's: the softmax is far from uniform.
  if (c.prior) l.prior = (torch::rand({c.B, c.Lq, c.Lk}, g, opt) * 3).requires_grad_(true);
  return l;
}

torch::Tensor MakeMask(const Case& c) {
  if (!c.mask) return {};
  auto mask = torch::ones({c.B, c.Lk}, torch::kBool);
  mask[0].narrow(0, c.Lk / 3, c.Lk / 3).fill_(false);              // a padded block
  if (c.B > 1) mask[c.B - 1].narrow(0, c.Lk - 7, 7).fill_(false);  // the tail
  return mask;
}

struct Result {
  torch::Tensor out, dq, dk, dv, dprior;
};

Result RunCase(const Case& c, torch::ScalarType dtype, bool fused,
               std::shared_ptr<WorkerPool> workers = nullptr) {
  const Leaves l = MakeLeaves(c, dtype, 7);
  const AttentionProblem p{l.q, l.k, l.v, l.prior, MakeMask(c), 0.3, c.mode, std::move(workers)};
  Result r;
  r.out = fused ? FusedAttention(p) : Reference(p);
  // A weighted sum: every output entry gets its own gradient.
  const auto w = torch::linspace(-1, 2, r.out.numel(), r.out.options()).view(r.out.sizes());
  (r.out * w).sum().backward();
  r.dq = l.q.grad();
  r.dk = l.k.grad();
  r.dv = l.v.grad();
  if (l.prior.defined()) r.dprior = l.prior.grad();
  return r;
}

void ExpectClose(const torch::Tensor& a, const torch::Tensor& b, double tolerance,
                 const std::string& what) {
  ASSERT_EQ(a.defined(), b.defined()) << what;
  if (!a.defined()) return;
  ASSERT_EQ(a.sizes(), b.sizes()) << what;
  const double scale = 1 + b.abs().max().item<double>();
  EXPECT_LT(testing::MaxAbsDiff(a, b), tolerance * scale) << what;
  EXPECT_GT(b.abs().max().item<double>(), 0) << what << " is all zero: nothing was tested";
}

void ExpectSameAsReference(const Case& c, torch::ScalarType dtype, double tolerance) {
  const Result fused = RunCase(c, dtype, true), plain = RunCase(c, dtype, false);
  ExpectClose(fused.out, plain.out, tolerance, "out");
  ExpectClose(fused.dq, plain.dq, tolerance, "dq");
  ExpectClose(fused.dk, plain.dk, tolerance, "dk");
  ExpectClose(fused.dv, plain.dv, tolerance, "dv");
  ExpectClose(fused.dprior, plain.dprior, tolerance, "dprior");
}

// Lk 1100 spans three key blocks (the running maximum and sum), Lq 150 three row blocks.
const std::vector<Case> kCases = {
    {2, 4, 150, 1100, 16, false, false, KeyMask::kAdd},  // self, no mask
    {2, 4, 150, 1100, 16, false, true, KeyMask::kAdd},   // self, padded keys
    {2, 3, 130, 90, 8, true, true, KeyMask::kFill},      // cross, one key block
    {3, 2, 70, 600, 16, true, true, KeyMask::kFill},     // cross, two key blocks
    {1, 4, 40, 33, 32, true, false, KeyMask::kFill},     // guided, no mask
};

TEST(FusedAttention, Float32ForwardAndGradientsEqualThePlainOps) {
  for (const Case& c : kCases) {
    SCOPED_TRACE(::testing::Message()
                 << c.Lq << "x" << c.Lk << " prior " << c.prior << " mask " << c.mask);
    ExpectSameAsReference(c, torch::kFloat32, 1e-5);
  }
}

TEST(FusedAttention, Float64ForwardAndGradientsEqualThePlainOps) {
  for (const Case& c : kCases) {
    SCOPED_TRACE(::testing::Message() << c.Lq << "x" << c.Lk);
    ExpectSameAsReference(c, torch::kFloat64, 1e-11);
  }
}

// Under CPU bf16 autocast the kernel's products take bf16 operands (softmax, statistics
// and accumulators float32): its error against the float32 result is bf16's, at most twice
// that of the plain ops under the same autocast (which round the scores and weights to bf16
// too). Where the loaded oneDNN has no bf16 GEMM with float32 output (PyPI's LibTorch 2.11
// keeps its oneDNN's symbols hidden) every tile product is rounded to bf16 as well: three
// times (measured there: 2.3 times on one part).
TEST(FusedAttention, Bf16AutocastStaysWithinThePlainAutocastError) {
  // srpose refuses bf16 where the CPU lacks it, so the kernel's bf16 path runs only there.
  SRPOSE_BF16_OR_SKIP(CheckPrecision(Precision::kBf16, torch::kCPU, "precision"));
  for (const Case& c : kCases) {
    SCOPED_TRACE(::testing::Message() << c.Lq << "x" << c.Lk << " prior " << c.prior);
    const Result exact = RunCase(c, torch::kFloat32, false);
    Result fused, plain;
    {
      const ScopedAutocast bf16(AutocastState::For(Precision::kBf16, at::kCPU));
      fused = RunCase(c, torch::kFloat32, true);
      plain = RunCase(c, torch::kFloat32, false);
    }
    const std::vector<std::pair<const char*, torch::Tensor Result::*>> parts = {
        {"out", &Result::out},
        {"dq", &Result::dq},
        {"dk", &Result::dk},
        {"dv", &Result::dv},
        {"dprior", &Result::dprior}};
    for (const auto& [name, part] : parts) {
      if (!(exact.*part).defined()) continue;
      ASSERT_EQ((fused.*part).scalar_type(), torch::kFloat32) << name;
      const double scale = 1 + (exact.*part).abs().max().item<double>();
      const double fused_error = testing::MaxAbsDiff(fused.*part, exact.*part) / scale;
      const double plain_error =
          testing::MaxAbsDiff((plain.*part).to(torch::kFloat32), exact.*part) / scale;
      EXPECT_LT(fused_error, 3e-2) << name;
      EXPECT_GT(fused_error, 0) << name << ": the products did not run in bf16";
      EXPECT_LT(fused_error, (HasOneDnnBf16Gemm() ? 2 : 3) * plain_error + 1e-3) << name;
      // oneDNN's products accumulate into float32, and nothing rounds the results to bf16.
      const auto rounded = (fused.*part).to(torch::kBFloat16).to(torch::kFloat32);
      if (HasOneDnnBf16Gemm()) {
        EXPECT_TRUE(rounded.ne(fused.*part).any().item<bool>()) << name;
      }
    }
  }
  const ScopedAutocast bf16(AutocastState::For(Precision::kBf16, at::kCPU));
  const auto q = torch::empty({8, 4, 1024, 16});
  EXPECT_TRUE(TakesFusedAttention(AttentionPath::kAuto, q.to(torch::kBFloat16), 1024));
  EXPECT_TRUE(UseFusedAttention(q));
  EXPECT_FALSE(UseFusedAttention(q.to(torch::kFloat64)));
}

// A batch element with every key masked attends uniformly in both modes, as the plain ops
// do; in kAdd mode its scores still get gradients, in kFill mode they do not.
TEST(FusedAttention, AViewWithEveryKeyMaskedAttendsUniformly) {
  for (const KeyMask mode : {KeyMask::kAdd, KeyMask::kFill}) {
    const Case c{2, 2, 20, 600, 8, true, true, mode};
    const Leaves l = MakeLeaves(c, torch::kFloat64, 3);
    auto mask = torch::ones({2, 600}, torch::kBool);
    mask[1].fill_(false);
    const AttentionProblem p{l.q, l.k, l.v, l.prior, mask, 0.5, mode, nullptr};
    const auto out = FusedAttention(p);
    const auto uniform = l.v[1].mean(1, true).expand({2, 20, 8});
    EXPECT_LT(testing::MaxAbsDiff(out[1], uniform), 1e-12);
    const auto w = torch::linspace(-1, 1, out.numel(), out.options()).view(out.sizes());
    (out * w).sum().backward();
    const auto dq = l.q.grad().clone(), dv = l.v.grad().clone();
    for (auto* t : {&l.q, &l.k, &l.v, &l.prior}) t->mutable_grad() = torch::Tensor();
    (Reference(p) * w).sum().backward();
    EXPECT_LT(testing::MaxAbsDiff(dq, l.q.grad()), 1e-11);
    EXPECT_LT(testing::MaxAbsDiff(dv, l.v.grad()), 1e-11);
  }
}

// Tasks own disjoint slices of every output, so the worker count changes no bit.
TEST(FusedAttention, OneWorkerAndTwoGiveTheSameBits) {
  const Case c{2, 4, 150, 700, 16, true, true, KeyMask::kFill};
  const int threads = Threads();
  SetThreads(1);
  const Result one = RunCase(c, torch::kFloat32, true);
  SetThreads(2);
  const Result two = RunCase(c, torch::kFloat32, true);
  // On a pool it is given (the model's), forward and backward alike.
  const Result given = RunCase(c, torch::kFloat32, true, std::make_shared<WorkerPool>(2, true));
  SetThreads(threads);
  for (const Result* r : {&two, &given}) {
    EXPECT_TRUE(torch::equal(one.out, r->out));
    EXPECT_TRUE(torch::equal(one.dq, r->dq));
    EXPECT_TRUE(torch::equal(one.dk, r->dk));
    EXPECT_TRUE(torch::equal(one.dv, r->dv));
    EXPECT_TRUE(torch::equal(one.dprior, r->dprior));
  }
}

// OpenBLAS's thread count is one process-wide setting: a product another thread runs
// meanwhile (a prefetching loader's detection, the estimator's lookahead) would take its
// split, and last bits, from the timing if the kernel or the fused inference changed it.
// This thread samples the count while another runs both, forward and backward.
TEST(FusedAttention, LeavesOpenBlasThreadCountToOtherThreads) {
  if (BlasThreads() == 0) GTEST_SKIP() << "the BLAS in use is not OpenBLAS";
  const int threads = Threads();
  SetThreads(2);
  const int count = BlasThreads();
  std::atomic<bool> done{false};
  std::exception_ptr error;
  std::thread work([&] {
    try {
      const Case c{2, 4, 150, 700, 16, true, true, KeyMask::kFill};
      for (int i = 0; i < 3; ++i) RunCase(c, torch::kFloat32, true);
      torch::NoGradGuard no_grad;  // the fused inference
      SRPose model(testing::SmallOptions(), 16);
      model->eval();
      for (int i = 0; i < 3; ++i) model->forward(testing::RandomInput(2, 300, 280, 16));
    } catch (...) {
      error = std::current_exception();
    }
    done = true;
  });
  int64_t samples = 0, changed = 0;
  while (!done) {
    ++samples;
    changed += BlasThreads() != count;
  }
  work.join();
  SetThreads(threads);
  if (error) std::rethrow_exception(error);
  EXPECT_EQ(changed, 0) << "of " << samples << " samples";
}

TEST(FusedAttention, RefusesOperandsItDoesNotTake) {
  const Case c{1, 2, 8, 8, 4, false, false, KeyMask::kAdd};
  const Leaves l = MakeLeaves(c, torch::kFloat32, 1);
  const auto bf16 = l.q.detach().to(torch::kBFloat16);
  EXPECT_THROW(FusedAttention({bf16, bf16, bf16, {}, {}, 1.0, KeyMask::kAdd, nullptr}), Error);
  EXPECT_THROW(FusedAttention({l.q, l.k.narrow(3, 0, 3), l.v, {}, {}, 1.0, KeyMask::kAdd, nullptr}),
               Error);
  EXPECT_THROW(
      FusedAttention({l.q, l.k, l.v, torch::ones({1, 8, 7}), {}, 1.0, KeyMask::kAdd, nullptr}),
      Error);
  EXPECT_THROW(
      FusedAttention({l.q, l.k, l.v, {}, torch::ones({1, 8}), 1.0, KeyMask::kAdd, nullptr}),
      Error);  // a float mask
  EXPECT_FALSE(UseFusedAttention(bf16));
  EXPECT_FALSE(UseFusedAttention(torch::empty({1, 1, 1, 1}, torch::kMeta)));
}

// auto takes the kernel at every size where its AVX-512 softmax runs (float32 scores), else
// from 2^25 scores (batch 8 x 4 heads x 1024 x 1024); fused wherever the kernel applies,
// plain never; names outside the three are refused.
TEST(FusedAttention, EachPathTakesTheKernelWhereItSays) {
  const auto q = torch::empty({8, 4, 1024, 16});
  const bool everywhere = SoftmaxRowsRunAvx512();
  EXPECT_TRUE(TakesFusedAttention(AttentionPath::kAuto, q, 1024));
  EXPECT_EQ(TakesFusedAttention(AttentionPath::kAuto, q, 1023), everywhere);
  EXPECT_EQ(TakesFusedAttention(AttentionPath::kAuto, q.narrow(0, 0, 1), 128), everywhere);
  const auto q64 = q.to(torch::kFloat64);  // the kernel's float64 softmax is ATen's
  EXPECT_TRUE(TakesFusedAttention(AttentionPath::kAuto, q64, 1024));
  EXPECT_FALSE(TakesFusedAttention(AttentionPath::kAuto, q64, 1023));
  EXPECT_TRUE(TakesFusedAttention(AttentionPath::kFused, q.narrow(2, 0, 3), 5));
  EXPECT_FALSE(TakesFusedAttention(AttentionPath::kPlain, q, 1024));
  EXPECT_FALSE(TakesFusedAttention(AttentionPath::kFused, q.to(torch::kBFloat16), 1024));
  EXPECT_EQ(ParseAttentionPath("auto"), AttentionPath::kAuto);
  EXPECT_EQ(ParseAttentionPath("fused"), AttentionPath::kFused);
  EXPECT_EQ(ParseAttentionPath("plain"), AttentionPath::kPlain);
  EXPECT_THROW(ParseAttentionPath("flash"), Error);
}

// The model with the kernel and without it: the same loss gradients for every parameter
// and for the descriptors (a trainable detector's path, through the prior).
testing::ModelGradients Gradients(SRPose& model, const PoseInput& in, AttentionPath path) {
  model->set_attention(path);
  return testing::Backward(model, in);
}

void ExpectModelGradientsEqual(const ModelOptions& options, const PoseInput& in,
                               double tolerance = 1e-5) {
  torch::manual_seed(5);
  SRPose model(options, 16);
  model->train();
  const auto fused = Gradients(model, in, AttentionPath::kFused);
  const auto plain = Gradients(model, in, AttentionPath::kPlain);
  ASSERT_EQ(fused.parameters.size(), plain.parameters.size());
  for (const auto& [name, grad] : plain.parameters) {
    ExpectClose(fused.parameters.at(name), grad, tolerance, name);
  }
  ExpectClose(fused.descriptors0, plain.descriptors0, tolerance, "descriptors0");
  ExpectClose(fused.descriptors1, plain.descriptors1, tolerance, "descriptors1");
}

TEST(FusedAttention, ModelGradientsEqualThePlainPath) {
  ModelOptions o = testing::SmallOptions();
  PoseInput in = testing::RandomInput(2, 40, 36, 16);
  in.mask0 = torch::ones({2, 40}, torch::kBool);
  in.mask0[1].narrow(0, 30, 10).fill_(false);
  in.mask1 = torch::ones({2, 36}, torch::kBool);
  in.mask1[0].narrow(0, 20, 16).fill_(false);
  ExpectModelGradientsEqual(o, in);
}

// Under bf16 autocast both paths round their products to bf16 (in different places): the
// whole model's gradients agree to bf16's precision.
TEST(FusedAttention, Bf16ModelGradientsAgreeWithThePlainPath) {
  // srpose refuses bf16 where the CPU lacks it, so the kernel's bf16 path runs only there.
  SRPOSE_BF16_OR_SKIP(CheckPrecision(Precision::kBf16, torch::kCPU, "precision"));
  PoseInput in = testing::RandomInput(2, 40, 36, 16);
  in.mask1 = torch::ones({2, 36}, torch::kBool);
  in.mask1[0].narrow(0, 20, 16).fill_(false);
  const ScopedAutocast bf16(AutocastState::For(Precision::kBf16, at::kCPU));
  ExpectModelGradientsEqual(testing::SmallOptions(), in, 5e-2);
}

TEST(FusedAttention, ObjectTaskAndAblationGradientsEqualThePlainPath) {
  PoseInput in = testing::RandomInput(2, 40, 36, 16);
  in.bbox0 = torch::tensor({{100.0, 80.0, 500.0, 400.0}, {0.0, 0.0, 320.0, 480.0}});
  ExpectModelGradientsEqual(testing::SmallOptions("object"), in);
  ModelOptions ablated = testing::SmallOptions();
  ablated.cross_attention = false;
  ablated.position_encoding = false;
  ExpectModelGradientsEqual(ablated, testing::RandomInput(1, 30, 24, 16));
  ModelOptions unguided = testing::SmallOptions();
  unguided.guidance = false;
  ExpectModelGradientsEqual(unguided, testing::RandomInput(1, 30, 24, 16));
}

// The kernel keeps row statistics, not the [B, H, M, N] softmax: the graph has no
// SoftmaxBackward node and the model's forward output is unchanged.
TEST(FusedAttention, TheGraphKeepsNoSoftmaxAndTheForwardIsThePlainOne) {
  SRPose model(testing::SmallOptions(), 16);
  const PoseInput in = testing::RandomInput(1, 24, 20, 16);
  model->set_attention(AttentionPath::kFused);
  const PoseOutput fused = model->forward(in);
  model->set_attention(AttentionPath::kPlain);
  const PoseOutput plain = model->forward(in);
  EXPECT_LT(testing::MaxAbsDiff(fused.rotation, plain.rotation), 1e-5);
  EXPECT_LT(testing::MaxAbsDiff(fused.translation, plain.translation), 1e-5);
  EXPECT_NE(fused.rotation.grad_fn(), nullptr);
  const std::map<std::string, int> nodes = testing::GraphNodes(fused.rotation);
  EXPECT_EQ(nodes.count("SoftmaxBackward0"), 0u);
  EXPECT_TRUE(std::any_of(nodes.begin(), nodes.end(), [](const auto& node) {
    return node.first.find("FusedAttentionFunction") != std::string::npos;
  }));
}

}  // namespace
}  // namespace srpose
