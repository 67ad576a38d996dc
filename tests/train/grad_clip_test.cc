// Gradient clipping on the device (train/grad_clip.h) equals LibTorch's clip_grad_norm_,
// clipped or not.
#include "srpose/train/grad_clip.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "testing/testing.h"

namespace srpose {
namespace {

std::vector<torch::Tensor> WithGradients(double scale) {
  std::vector<torch::Tensor> params = {torch::randn({5, 3}).requires_grad_(),
                                       torch::randn({7}).requires_grad_(),
                                       torch::randn({2, 2}).requires_grad_()};
  params[0].mutable_grad() = torch::randn({5, 3}) * scale;
  params[1].mutable_grad() = torch::randn({7}) * scale;  // params[2]: no gradient
  return params;
}

TEST(ClipGradNorm, EqualsLibTorchsClippingWhetherItClipsOrNot) {
  for (const double scale : {0.01, 10.0}) {
    const auto ours = WithGradients(scale);
    std::vector<torch::Tensor> theirs;
    for (const auto& p : ours) {
      auto q = p.detach().clone().requires_grad_();
      if (p.grad().defined()) q.mutable_grad() = p.grad().clone();
      theirs.push_back(q);
    }
    ClipGradNorm(ours, 1.0);
    torch::nn::utils::clip_grad_norm_(theirs, 1.0);
    for (size_t i = 0; i < 2; ++i) {
      EXPECT_LE(testing::MaxAbsDiff(ours[i].grad(), theirs[i].grad()), 1e-6) << scale << " " << i;
    }
    EXPECT_FALSE(ours[2].grad().defined());
    const double norm =
        torch::cat({ours[0].grad().reshape(-1), ours[1].grad().reshape(-1)}).norm().item<double>();
    if (scale > 1) {
      EXPECT_NEAR(norm, 1.0, 1e-5);  // clipped to max_norm
    } else {
      EXPECT_LT(norm, 1.0);  // left as it was
    }
  }
}

}  // namespace
}  // namespace srpose
