// Invariants of the SRPose forward pass (docs/MODEL.md): keypoint permutation, the IC scaling
// property, batch padding, the object prompt, the 6D rotation and loss gradients.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <limits>

#include "model/model_testing.h"
#include "srpose/core/error.h"
#include "srpose/geometry/rotation.h"
#include "srpose/model/loss.h"
#include "srpose/model/pose_input.h"
#include "srpose/model/srpose_model.h"
#include "testing/testing.h"

namespace srpose {
namespace {

using testing::MaxAbsDiff;

PoseOutput Forward(SRPose& model, const PoseInput& in) {
  torch::NoGradGuard no_grad;
  model->eval();
  return model->forward(in);
}

TEST(ModelInvariants, PermutingKeypointsKeepsThePose) {
  SRPose model(testing::SmallOptions(), 16);
  PoseInput in = testing::RandomInput(2, 50, 40, 16);
  const PoseOutput ref = Forward(model, in);
  const auto p0 = torch::randperm(50), p1 = torch::randperm(40);
  PoseInput perm = in;
  perm.keypoints0 = in.keypoints0.index_select(1, p0);
  perm.descriptors0 = in.descriptors0.index_select(1, p0);
  perm.keypoints1 = in.keypoints1.index_select(1, p1);
  perm.descriptors1 = in.descriptors1.index_select(1, p1);
  const PoseOutput out = Forward(model, perm);
  EXPECT_LT(MaxAbsDiff(out.rotation, ref.rotation), 1e-5);
  EXPECT_LT(MaxAbsDiff(out.translation, ref.translation), 1e-5);
}

TEST(ModelInvariants, ScalingKeypointsWithKKeepsThePose) {
  SRPose model(testing::SmallOptions(), 16);
  PoseInput in = testing::RandomInput(1, 30, 35, 16);
  const PoseOutput ref = Forward(model, in);
  PoseInput scaled = in;
  const auto s0 = torch::tensor({2.5f, 2.5f, 1.0f}).view({1, 3, 1});
  const auto s1 = torch::tensor({0.5f, 0.5f, 1.0f}).view({1, 3, 1});
  scaled.keypoints0 = in.keypoints0 * 2.5;
  scaled.intrinsics0 = in.intrinsics0 * s0;  // first two rows scaled
  scaled.keypoints1 = in.keypoints1 * 0.5;
  scaled.intrinsics1 = in.intrinsics1 * s1;
  const PoseOutput out = Forward(model, scaled);
  EXPECT_LT(MaxAbsDiff(out.rotation, ref.rotation), 1e-4);
  EXPECT_LT(MaxAbsDiff(out.translation, ref.translation), 1e-4);
  // Without calibration the same scaling changes the input, so the check above can fail.
  PoseInput moved = in;
  moved.keypoints0 = in.keypoints0 * 2.5;
  EXPECT_GT(MaxAbsDiff(Forward(model, moved).rotation, ref.rotation), 1e-4);
}

TEST(ModelInvariants, PaddedBatchEqualsEachPairAlone) {
  SRPose model(testing::SmallOptions(), 16);
  const PoseInput a = testing::RandomInput(1, 30, 25, 16);
  const PoseInput b = testing::RandomInput(1, 20, 40, 16);
  PoseInput batch;
  // Zero rows, as srpose/train/collate.h pads (zero descriptors must not give a NaN prior).
  auto pad = [](const torch::Tensor& t, int64_t n) {
    return torch::cat({t, torch::zeros({1, n - t.size(1), t.size(2)})}, 1);
  };
  batch.keypoints0 = torch::cat({a.keypoints0, pad(b.keypoints0, 30)});
  batch.descriptors0 = torch::cat({a.descriptors0, pad(b.descriptors0, 30)});
  batch.keypoints1 = torch::cat({pad(a.keypoints1, 40), b.keypoints1});
  batch.descriptors1 = torch::cat({pad(a.descriptors1, 40), b.descriptors1});
  batch.intrinsics0 = torch::cat({a.intrinsics0, b.intrinsics0});
  batch.intrinsics1 = torch::cat({a.intrinsics1, b.intrinsics1});
  batch.mask0 = torch::arange(30).unsqueeze(0).lt(torch::tensor({30, 20}).unsqueeze(1));
  batch.mask1 = torch::arange(40).unsqueeze(0).lt(torch::tensor({25, 40}).unsqueeze(1));
  const PoseOutput out = Forward(model, batch);
  const PoseOutput ra = Forward(model, a), rb = Forward(model, b);
  EXPECT_LT(MaxAbsDiff(out.rotation[0], ra.rotation[0]), 1e-5);
  EXPECT_LT(MaxAbsDiff(out.rotation[1], rb.rotation[0]), 1e-5);
  EXPECT_LT(MaxAbsDiff(out.translation[0], ra.translation[0]), 1e-5);
  EXPECT_LT(MaxAbsDiff(out.translation[1], rb.translation[0]), 1e-5);
}

TEST(ModelInvariants, ObjectBatchWithDifferentInBoxCountsEqualsEachAlone) {
  SRPose model(testing::SmallOptions("object"), 16);
  PoseInput in = testing::RandomInput(2, 60, 50, 16);
  in.bbox0 = torch::tensor({{100.0f, 100.0f, 400.0f, 350.0f}, {0.0f, 0.0f, 200.0f, 150.0f}});
  const PoseOutput out = Forward(model, in);
  const auto counts = out.valid0.sum(1);
  EXPECT_NE(counts[0].item<int64_t>(), counts[1].item<int64_t>());
  for (int64_t b = 0; b < 2; ++b) {
    PoseInput one;
    one.keypoints0 = in.keypoints0.narrow(0, b, 1);
    one.descriptors0 = in.descriptors0.narrow(0, b, 1);
    one.keypoints1 = in.keypoints1.narrow(0, b, 1);
    one.descriptors1 = in.descriptors1.narrow(0, b, 1);
    one.intrinsics0 = in.intrinsics0.narrow(0, b, 1);
    one.intrinsics1 = in.intrinsics1.narrow(0, b, 1);
    one.bbox0 = in.bbox0.narrow(0, b, 1);
    const PoseOutput alone = Forward(model, one);
    EXPECT_LT(MaxAbsDiff(out.rotation[b], alone.rotation[0]), 1e-5) << b;
    EXPECT_LT(MaxAbsDiff(out.translation[b], alone.translation[0]), 1e-5) << b;
    EXPECT_EQ(alone.valid0.sum().item<int64_t>(), counts[b].item<int64_t>());
  }
  // Kept keypoints lie in the box (index 0 is the zeroed quirk entry, at (0, 0)).
  const auto kept = out.index0[0].masked_select(out.valid0[0]);
  for (int64_t i = 0; i < kept.size(0); ++i) {
    const auto p = in.keypoints0[0][kept[i].item<int64_t>()];
    if (kept[i].item<int64_t>() == 0) continue;
    EXPECT_GE(p[0].item<float>(), 100.0f);
    EXPECT_LE(p[0].item<float>(), 400.0f);
  }
}

// The box test reads keypoint 0 where it is, before the prompt zeroes it (as released): in
// the box it is kept, outside it is not.
TEST(ModelInvariants, KeypointZeroIsKeptWhereItLiesInTheBox) {
  SRPose model(testing::SmallOptions("object"), 16);
  PoseInput in = testing::RandomInput(1, 40, 30, 16);
  in.keypoints0[0][0][0] = 150.0f;
  in.keypoints0[0][0][1] = 120.0f;
  for (const bool inside : {true, false}) {
    in.bbox0 = inside ? torch::tensor({{100.0f, 100.0f, 200.0f, 200.0f}})
                      : torch::tensor({{300.0f, 300.0f, 400.0f, 400.0f}});
    const PoseOutput out = Forward(model, in);
    const auto kept = out.index0[0].masked_select(out.valid0[0]);
    EXPECT_EQ((kept == 0).any().item<bool>(), inside);
  }
}

// model.released_box_padding: the prompt's padding copies attend, as in the released code,
// so the pair with fewer in-box keypoints gets another pose in the batch than alone (the
// other one, unpadded, keeps its pose; the same weights either way).
TEST(ModelInvariants, ReleasedBoxPaddingAttendsSoTheShorterPairDependsOnItsBatch) {
  ModelOptions options = testing::SmallOptions("object");
  torch::manual_seed(3);
  SRPose masked(options, 16);
  options.released_box_padding = true;
  SRPose released(options, 16);
  torch::NoGradGuard no_grad;
  for (size_t i = 0; i < masked->parameters().size(); ++i)
    released->parameters()[i].copy_(masked->parameters()[i]);
  PoseInput in = testing::RandomInput(2, 60, 50, 16);
  in.bbox0 = torch::tensor({{100.0f, 100.0f, 400.0f, 350.0f}, {0.0f, 0.0f, 200.0f, 150.0f}});
  const PoseOutput a = Forward(masked, in), b = Forward(released, in);
  const auto counts = a.valid0.sum(1);
  const int64_t shorter = counts[0].item<int64_t>() < counts[1].item<int64_t>() ? 0 : 1;
  EXPECT_TRUE(torch::equal(a.valid0, b.valid0));
  EXPECT_TRUE(torch::equal(a.index0, b.index0));
  EXPECT_GT(MaxAbsDiff(a.translation[shorter], b.translation[shorter]), 1e-4);
  EXPECT_LT(MaxAbsDiff(a.translation[1 - shorter], b.translation[1 - shorter]), 1e-5);
  PoseInput one = in;
  for (auto* t : {&one.keypoints0, &one.descriptors0, &one.keypoints1, &one.descriptors1,
                  &one.intrinsics0, &one.intrinsics1, &one.bbox0})
    *t = t->narrow(0, shorter, 1);
  EXPECT_LT(MaxAbsDiff(Forward(masked, one).translation, Forward(released, one).translation), 1e-6);
}

// The prior S without a gradient to keep (frozen or cached descriptors) comes from one GEMM
// that writes 0.5 n0 n1^T + 0.5; with one (a trainable detector) from autograd's ops: the
// same pose either way, in training mode and in evaluation.
TEST(ModelInvariants, PriorWithoutDescriptorGradientsEqualsTheAutogradPrior) {
  SRPose model(testing::SmallOptions(), 16);
  const PoseInput in = testing::RandomInput(2, 33, 41, 16);
  PoseInput trainable = in;
  trainable.descriptors0 = in.descriptors0.clone().requires_grad_();
  trainable.descriptors1 = in.descriptors1.clone().requires_grad_();
  model->train();
  const PoseOutput frozen = model->forward(in), tracked = model->forward(trainable);
  ASSERT_TRUE(tracked.rotation.requires_grad());
  EXPECT_LT(MaxAbsDiff(frozen.rotation, tracked.rotation), 1e-5);
  EXPECT_LT(MaxAbsDiff(frozen.translation, tracked.translation), 1e-5);
  const PoseOutput evaluated = Forward(model, in);
  EXPECT_LT(MaxAbsDiff(evaluated.translation, tracked.translation), 1e-5);
}

TEST(ModelInvariants, SixDRotationIsOrthonormalWithDetOne) {
  const auto r6 = torch::randn({1000, 6}, torch::kFloat64) * 3;
  const auto R = geometry::Rotation6dToMatrix(r6);
  const auto I = torch::eye(3, torch::kFloat64).expand({1000, 3, 3});
  EXPECT_LT(MaxAbsDiff(torch::matmul(R.transpose(1, 2), R), I), 1e-10);
  EXPECT_LT(MaxAbsDiff(torch::det(R), torch::ones({1000}, torch::kFloat64)), 1e-10);
  // The first column is the normalised first vector.
  const auto a = r6.narrow(1, 0, 3);
  EXPECT_LT(MaxAbsDiff(R.select(2, 0), a / a.norm(2, -1, true)), 1e-10);
}

TEST(ModelInvariants, AblationsChangeTheComputationAndStayFinite) {
  PoseInput in = testing::RandomInput(1, 20, 20, 16);
  in.image_size0 = torch::tensor({{640.0f, 480.0f}});
  in.image_size1 = torch::tensor({{640.0f, 480.0f}});
  for (const char* flag :
       {"guidance", "cross_attention", "position_encoding", "intrinsic_calibration"}) {
    ModelOptions o = testing::SmallOptions();
    torch::manual_seed(7);
    SRPose full(o, 16);
    if (std::string(flag) == "guidance") o.guidance = false;
    if (std::string(flag) == "cross_attention") o.cross_attention = false;
    if (std::string(flag) == "position_encoding") o.position_encoding = false;
    if (std::string(flag) == "intrinsic_calibration") o.intrinsic_calibration = false;
    torch::manual_seed(7);
    SRPose ablated(o, 16);
    const PoseOutput a = Forward(full, in), b = Forward(ablated, in);
    EXPECT_TRUE(torch::isfinite(b.rotation).all().item<bool>()) << flag;
    EXPECT_GT(MaxAbsDiff(a.rotation, b.rotation), 1e-6) << flag;
  }
  ModelOptions o = testing::SmallOptions();
  o.cross_attention = false;
  SRPose no_cross(o, 16);
  EXPECT_TRUE(no_cross->named_parameters().contains("transformers.0.cross_attn.Wqkv.weight"));
  SRPose same_width(testing::SmallOptions(), 32);
  EXPECT_FALSE(same_width->named_parameters().contains("input_proj.weight"));
}

TEST(ModelInvariants, RefusesBadInputs) {
  SRPose model(testing::SmallOptions(), 16);
  PoseInput in = testing::RandomInput(1, 10, 10, 16);
  PoseInput nan = in;
  nan.keypoints0 = in.keypoints0.clone();
  nan.keypoints0[0][3][0] = NAN;
  EXPECT_THROW(Forward(model, nan), Error);
  PoseInput singular = in;
  singular.intrinsics1 = torch::zeros({1, 3, 3});
  EXPECT_THROW(Forward(model, singular), Error);
  PoseInput wrong_dim = in;
  wrong_dim.descriptors0 = torch::randn({1, 10, 8});
  EXPECT_THROW(Forward(model, wrong_dim), Error);
  PoseInput empty = in;
  empty.keypoints1 = torch::zeros({1, 0, 2});
  empty.descriptors1 = torch::zeros({1, 0, 16});
  EXPECT_THROW(Forward(model, empty), Error);
  SRPose object(testing::SmallOptions("object"), 16);
  EXPECT_THROW(Forward(object, in), Error);  // no box
  PoseInput inverted = in;
  inverted.bbox0 = torch::tensor({{300.0f, 10.0f, 100.0f, 200.0f}});
  EXPECT_THROW(Forward(object, inverted), Error);
}

TEST(Loss, GradientsMatchFiniteDifferences) {
  ModelOptions o = testing::SmallOptions();
  o.d_model = 8;
  o.num_heads = 2;
  o.n_layers = 1;
  SRPose model(o, 4);
  model->to(torch::kFloat64);
  PoseInput in = testing::RandomInput(2, 6, 5, 4);
  for (auto* t : {&in.keypoints0, &in.keypoints1, &in.descriptors0, &in.descriptors1,
                  &in.intrinsics0, &in.intrinsics1}) {
    *t = t->to(torch::kFloat64);
  }
  const auto R_gt = geometry::Rotation6dToMatrix(torch::randn({2, 6}, torch::kFloat64));
  const auto t_gt = torch::randn({2, 3}, torch::kFloat64);
  auto loss_value = [&] {
    const PoseOutput out = model->forward(in);
    return PoseLoss(out.rotation, out.translation, R_gt, t_gt, LossOptions{}).total;
  };
  model->zero_grad();
  loss_value().backward();
  int checked = 0;
  for (auto& p : model->named_parameters()) {
    if (p.key().find("regressor") == std::string::npos &&
        p.key().find("posenc") == std::string::npos && p.key().find("to_qk") == std::string::npos) {
      continue;
    }
    auto flat = p.value().view(-1);
    const auto grad = p.value().grad().view(-1);
    for (int64_t i = 0; i < std::min<int64_t>(3, flat.numel()); ++i) {
      torch::NoGradGuard no_grad;
      const double eps = 1e-6, orig = flat[i].item<double>();
      flat[i] = orig + eps;
      const double up = loss_value().item<double>();
      flat[i] = orig - eps;
      const double down = loss_value().item<double>();
      flat[i] = orig;
      const double numeric = (up - down) / (2 * eps);
      EXPECT_NEAR(grad[i].item<double>(), numeric, 1e-6 + 1e-4 * std::abs(numeric))
          << p.key() << "[" << i << "]";
      ++checked;
    }
  }
  EXPECT_GE(checked, 12);
}

TEST(Loss, ZeroAtGroundTruthAndWeightsApply) {
  const auto R = geometry::Rotation6dToMatrix(torch::randn({4, 6}, torch::kFloat64));
  const auto t = torch::randn({4, 3}, torch::kFloat64);
  const LossTerms zero = PoseLoss(R, t, R, t, LossOptions{});
  // Angles are floored by the 0.99999 clip: arccos(0.99999) = 0.004472 rad, Huber = x^2 / 2.
  const double floor = std::acos(0.99999);
  EXPECT_NEAR(zero.Term("rotation_angle").item<double>(), 0.5 * floor * floor, 1e-9);
  EXPECT_NEAR(zero.Term("translation").item<double>(), 0.0, 1e-12);
  const auto R2 = geometry::Rotation6dToMatrix(torch::randn({4, 6}, torch::kFloat64));
  LossOptions only_rotation;
  only_rotation.translation_angle = only_rotation.translation =
      only_rotation.translation_direction = 0;
  const LossTerms terms = PoseLoss(R2, t * 2, R, t, only_rotation);
  EXPECT_NEAR(terms.total.item<double>(), terms.Term("rotation_angle").item<double>(), 1e-12);
  EXPECT_GT(terms.Term("translation").item<double>(), 0.0);
  EXPECT_THROW(terms.Term("rotation"), Error);
}

TEST(Loss, TermsFollowTheirNamesAndTheWeightedSumInOrder) {
  const auto R = geometry::Rotation6dToMatrix(torch::randn({3, 6}));
  const auto R_gt = geometry::Rotation6dToMatrix(torch::randn({3, 6}));
  const auto t = torch::randn({3, 3}), t_gt = torch::randn({3, 3});
  LossOptions options;
  options.rotation_angle = 0.5, options.translation_angle = 2, options.translation = 0.25;
  options.translation_direction = 3;
  const LossTerms terms = PoseLoss(R, t, R_gt, t_gt, options);
  ASSERT_EQ(LossTermNames(), (std::vector<std::string>{"rotation_angle", "translation_angle",
                                                       "translation", "translation_direction"}));
  ASSERT_EQ(terms.terms.size(), 4u);
  EXPECT_EQ(options.Weights(), (std::vector<double>{0.5, 2, 0.25, 3}));
  // Each term by its definition (docs/MODEL.md), and the float32 total summed left to right.
  namespace F = torch::nn::functional;
  const auto huber = F::HuberLossFuncOptions().delta(1.0).reduction(torch::kMean);
  const auto angle = geometry::RotationAngle(R, R_gt);
  EXPECT_TRUE(torch::equal(terms.Term("rotation_angle"),
                           F::huber_loss(angle, torch::zeros_like(angle), huber)));
  EXPECT_TRUE(torch::equal(terms.Term("translation"), F::huber_loss(t, t_gt, huber)));
  const auto expected =
      0.5 * terms.terms[0] + 2 * terms.terms[1] + 0.25 * terms.terms[2] + 3 * terms.terms[3];
  EXPECT_TRUE(torch::equal(terms.total, expected));
}

}  // namespace
}  // namespace srpose

namespace srpose {
namespace {

// q, k, v reach attention with a last stride of 1 (CUDA's fused kernels need it), and equal
// the released interleaved reading of Wqkv's output (feature h * 3dh + j * 3 + c).
TEST(SelfBlockHeads, HaveALastStrideOfOneAndEqualTheInterleavedProjection) {
  const int64_t B = 2, M = 7, d = 32, H = 4, dh = d / H;
  SelfBlock block(d, H);
  const auto x = torch::randn({B, M, d});
  const auto e = torch::randn({B, M, dh});
  const auto params = block->named_parameters();
  const auto interleaved =
      torch::nn::functional::linear(x, params["Wqkv.weight"], params["Wqkv.bias"])
          .view({B, M, H, dh, 3});
  for (const bool encoded : {false, true}) {
    const auto heads = block->Project(x, encoded ? e : torch::Tensor());
    const torch::Tensor got[] = {heads.q, heads.k, heads.v};
    for (int c = 0; c < 3; ++c) {
      EXPECT_EQ(got[c].sizes(), torch::IntArrayRef({B, H, M, dh}));
      EXPECT_EQ(got[c].stride(-1), 1)
          << "operand " << c << (encoded ? " with" : " without") << " the encoding";
      auto want = interleaved.select(-1, c);
      if (encoded && c < 2) want = want + e.unsqueeze(2);
      EXPECT_LE(testing::MaxAbsDiff(got[c], want.transpose(1, 2)), 1e-6) << "operand " << c;
    }
  }
}

// forward checks what it is given unless the caller has (PoseInput::checked): the trainer
// checks a batch once on the host and the device then never waits for a check's .item().
TEST(PoseInputChecks, ForwardChecksUnlessTheInputIsMarkedChecked) {
  SRPose model(testing::SmallOptions(), 16);
  model->eval();
  torch::NoGradGuard no_grad;
  PoseInput in = testing::RandomInput(1, 8, 9, 16);
  in.keypoints0[0][3][0] = std::numeric_limits<float>::quiet_NaN();
  try {
    model->forward(in);
    FAIL() << "NaN keypoints were not refused";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'keypoints0' contains NaN"), std::string::npos)
        << e.what();
  }
  in.checked = true;
  EXPECT_NO_THROW(model->forward(in));
}

// Batch padding runs where the features are: on a device the host cannot read (meta), the
// batch is made there, which a copy through the host would refuse.
TEST(MakePoseInput, PadsOnTheDeviceOfTheFeatures) {
  const torch::Device meta(torch::kMeta);
  std::vector<RegressorPair> pairs(2);
  for (size_t b = 0; b < pairs.size(); ++b) {
    for (RegressorView* v : {&pairs[b].view0, &pairs[b].view1}) {
      const int64_t m = 5 + static_cast<int64_t>(b);
      v->keypoints = torch::rand({m, 2}) * 50;
      v->descriptors = torch::empty({m, 16}, torch::TensorOptions().device(meta));
      v->camera.K << 100, 0, 32, 0, 100, 24, 0, 0, 1;
    }
  }
  const PoseInput in = MakePoseInput(pairs, meta);
  EXPECT_TRUE(in.descriptors0.is_meta());
  EXPECT_EQ(in.descriptors0.sizes(), torch::IntArrayRef({2, 6, 16}));
  EXPECT_TRUE(in.mask0.is_meta());
}

}  // namespace
}  // namespace srpose
