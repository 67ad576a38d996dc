// The model under bf16 autocast and its attention kernels: the explicit self attention is
// attention over the unmasked keys, scaled_dot_product_attention (LibTorch >= 2.1) equals
// it, and activation recomputation reruns a layer under the forward's autocast.
#include "srpose/core/precision.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "model/model_testing.h"
#include "srpose/core/error.h"
#include "srpose/core/torch_compat.h"
#include "srpose/model/srpose_model.h"
#include "testing/testing.h"

namespace srpose {
namespace {

struct Qkv {
  torch::Tensor q, k, v, mask;
};

// Two pairs, 4 heads, 10 queries and keys of 8 dims; pair 1's last 3 keys are padding.
Qkv RandomQkv() {
  Qkv a{torch::randn({2, 4, 10, 8}), torch::randn({2, 4, 10, 8}), torch::randn({2, 4, 10, 8}),
        torch::ones({2, 1, 1, 10}, torch::kBool)};
  a.mask.select(0, 1).narrow(-1, 7, 3).fill_(false);
  return a;
}

TEST(SelfAttention, MaskedKeysAreLeftOut) {
  const Qkv a = RandomQkv();
  const auto out = SelfAttention(a.q, a.k, a.v, a.mask, false);
  const auto k7 = a.k.select(0, 1).narrow(1, 0, 7).unsqueeze(0);
  const auto v7 = a.v.select(0, 1).narrow(1, 0, 7).unsqueeze(0);
  const auto alone = SelfAttention(a.q.select(0, 1).unsqueeze(0), k7, v7, torch::Tensor(), false);
  EXPECT_LT(testing::MaxAbsDiff(out.select(0, 1), alone.squeeze(0)), 1e-6);
  // Known value: one key means its value, whatever the query.
  const auto one = SelfAttention(a.q, a.k.narrow(2, 0, 1), a.v.narrow(2, 0, 1), {}, false);
  EXPECT_LT(testing::MaxAbsDiff(one, a.v.narrow(2, 0, 1).expand_as(one)), 1e-6);
}

TEST(SelfAttention, ScaledDotProductAttentionEqualsTheExplicitProduct) {
  const Qkv a = RandomQkv();
#if SRPOSE_HAS_SDPA
  for (const auto& mask : {a.mask, torch::Tensor()}) {
    EXPECT_LT(testing::MaxAbsDiff(SelfAttention(a.q, a.k, a.v, mask, true),
                                  SelfAttention(a.q, a.k, a.v, mask, false)),
              1e-5);
  }
#else
  EXPECT_THROW(SelfAttention(a.q, a.k, a.v, a.mask, true), Error) << "LibTorch " << TORCH_VERSION;
#endif
}

TEST(Bf16Autocast, OutputsAreFloat32AndCloseToFp32) {
  SRPose model(testing::SmallOptions(), 16);
  model->eval();
  const PoseInput in = testing::RandomInput(2, 32, 28, 16);
  torch::NoGradGuard no_grad;
  const PoseOutput fp32 = model->forward(in);
  PoseOutput bf16;
  {
    const ScopedAutocast autocast(AutocastState::For(Precision::kBf16, at::kCPU));
    bf16 = model->forward(in);
  }
  EXPECT_EQ(bf16.rotation.scalar_type(), torch::kFloat32);
  EXPECT_EQ(bf16.translation.scalar_type(), torch::kFloat32);
  EXPECT_FALSE(torch::equal(fp32.rotation, bf16.rotation)) << "autocast did not apply";
  EXPECT_LT(testing::MaxAbsDiff(fp32.rotation, bf16.rotation), 5e-2);
  EXPECT_LT(testing::MaxAbsDiff(fp32.translation, bf16.translation), 5e-2);
}

std::map<std::string, torch::Tensor> Bf16Gradients(SRPose& model, const PoseInput& in,
                                                   bool recompute) {
  model->set_recompute_layers(recompute);
  model->zero_grad();
  PoseOutput out;
  {
    const ScopedAutocast autocast(AutocastState::For(Precision::kBf16, at::kCPU));
    out = model->forward(in);
  }
  (out.rotation.sum() + out.translation.sum()).backward();  // outside autocast, as trained
  std::map<std::string, torch::Tensor> g;
  for (const auto& p : model->named_parameters()) {
    if (p.value().grad().defined()) g[p.key()] = p.value().grad().clone();
  }
  return g;
}

TEST(Bf16Autocast, RecomputedLayersRerunUnderTheForwardsAutocast) {
  SRPose model(testing::SmallOptions(), 16);
  model->train();
  const PoseInput in = testing::RandomInput(2, 24, 20, 16);
  const auto plain = Bf16Gradients(model, in, false);
  const auto recomputed = Bf16Gradients(model, in, true);
  ASSERT_EQ(plain.size(), recomputed.size());
  for (const auto& [name, grad] : plain) {
    EXPECT_EQ(grad.scalar_type(), torch::kFloat32) << name;  // float32 master weights
    EXPECT_LT(testing::MaxAbsDiff(grad, recomputed.at(name)),
              1e-6 * (1 + grad.abs().max().item<double>()))
        << name;
  }
}

}  // namespace
}  // namespace srpose
