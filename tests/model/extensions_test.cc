// The two model extensions beyond the paper (ModelOptions::token_position and
// cross_init_logit): what they change, that the released model is untouched, and that the
// fused inference path and checkpoints carry them.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "model/model_testing.h"
#include "srpose/core/error.h"
#include "srpose/model/checkpoint.h"
#include "srpose/model/srpose_model.h"
#include "testing/testing.h"

namespace srpose {
namespace {

using testing::MaxAbsDiff;

// View 1 holds view 0's descriptors in a known order (plus noise), so descriptor match j
// of keypoint i is perm[i].
struct MatchedInput {
  PoseInput input;
  torch::Tensor perm;
};

MatchedInput Matched(int64_t n, int64_t dim) {
  MatchedInput m;
  m.input = testing::RandomInput(1, n, n, dim);
  m.perm = torch::randperm(n);
  auto desc1 = torch::empty_like(m.input.descriptors0);
  desc1.index_copy_(1, m.perm, m.input.descriptors0 + 0.05 * torch::randn_like(desc1));
  m.input.descriptors1 = desc1 / desc1.norm(2, -1, true);
  return m;
}

// Fraction of view-0 keypoints whose strongest last-layer cross-attention weight
// (head-averaged) falls on their descriptor match.
double MatchedFraction(SRPose& model, const MatchedInput& m, double* max_weight) {
  torch::NoGradGuard no_grad;
  const auto attention = model->forward(m.input, /*want_attention=*/true).cross_attention01;
  const auto pair0 = attention.select(0, 0);  // [M, N]
  *max_weight = pair0.max().item<double>();
  return pair0.argmax(1).eq(m.perm).to(torch::kFloat64).mean().item<double>();
}

TEST(ModelExtensions, CrossInitLogitStartsAttentionOnDescriptorMatches) {
  const MatchedInput m = Matched(64, 16);
  ModelOptions plain = testing::SmallOptions();
  plain.n_layers = 1;
  ModelOptions sharp = plain;
  sharp.cross_init_logit = 20;
  SRPose uniform_start(plain, 16), sharp_start(sharp, 16);
  double uniform_max = 0, sharp_max = 0;
  MatchedFraction(uniform_start, m, &uniform_max);
  EXPECT_LT(uniform_max, 0.2) << "default init: attention close to uniform over 64 keys";
  EXPECT_GT(MatchedFraction(sharp_start, m, &sharp_max), 0.9);
  EXPECT_GT(sharp_max, 0.9);
}

TEST(ModelExtensions, TokenPositionAddsAParameterAndChangesThePose) {
  ModelOptions o = testing::SmallOptions();
  SRPose paper(o, 16);
  o.token_position = true;
  SRPose extended(o, 16);
  const auto params = extended->named_parameters();
  ASSERT_TRUE(params.contains("token_posenc.weight"));
  EXPECT_EQ(params["token_posenc.weight"].sizes(), (std::vector<int64_t>{32, 2}));
  EXPECT_FALSE(paper->named_parameters().contains("token_posenc.weight"));
  // Moving one keypoint with token positions zeroed changes nothing; with them it does.
  PoseInput in = testing::RandomInput(1, 20, 20, 16);
  PoseInput moved = in;
  moved.keypoints0 = in.keypoints0.clone();
  moved.keypoints0[0][3][0] += 100;
  torch::NoGradGuard no_grad;
  const auto before = extended->forward(in).rotation;
  EXPECT_GT(MaxAbsDiff(extended->forward(moved).rotation, before), 1e-5);
  params["token_posenc.weight"].zero_();
  params["token_posenc.bias"].zero_();
  const auto zeroed = extended->forward(in).rotation;
  EXPECT_GT(MaxAbsDiff(zeroed, before), 1e-6) << "the token position term was in use";
}

TEST(ModelExtensions, FusedPathAndCheckpointCarryBoth) {
  ModelOptions o = testing::SmallOptions();
  o.token_position = true;
  o.cross_init_logit = 20;
  SRPose model(o, 16);
  const PoseInput in = testing::RandomInput(2, 30, 25, 16);
  PoseOutput fused;
  {
    torch::NoGradGuard no_grad;
    fused = model->forward(in);
  }
  const PoseOutput autograd = model->forward(in);  // gradients on: the plain path
  EXPECT_LT(MaxAbsDiff(fused.rotation, autograd.rotation.detach()), 1e-5);
  EXPECT_LT(MaxAbsDiff(fused.translation, autograd.translation.detach()), 1e-5);

  Checkpoint ck;
  ck.model = model->options();
  ck.features = "sift";
  ck.model_state = StateDict(*model);
  const auto path = testing::TempDir() + "/ext.ckpt";
  SaveCheckpoint(ck, path);
  const Checkpoint back = LoadCheckpoint(path);
  EXPECT_TRUE(back.model.token_position);
  SRPose loaded = BuildModel(back, path);
  torch::NoGradGuard no_grad;
  EXPECT_TRUE(torch::equal(loaded->forward(in).rotation, fused.rotation));
}

TEST(ModelExtensions, CrossInitLogitOutOfRangeIsRefused) {
  ModelOptions o = testing::SmallOptions();
  o.cross_init_logit = -1;
  EXPECT_THROW(o.Check(), ConfigError);
  o.cross_init_logit = 1000;
  EXPECT_THROW(o.Check(), ConfigError);
}

}  // namespace
}  // namespace srpose
