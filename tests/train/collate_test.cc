#include "srpose/train/collate.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "srpose/core/error.h"

namespace srpose {
namespace {

PairFeatures Pair(int m, int n, int d, float base) {
  PairFeatures p;
  p.keypoints0 = torch::arange(2 * m, torch::kFloat32).reshape({m, 2}) + base;
  p.descriptors0 = torch::ones({m, d}) * base;
  p.keypoints1 = torch::arange(2 * n, torch::kFloat32).reshape({n, 2}) - base;
  p.descriptors1 = torch::ones({n, d}) * -base;
  p.camera0.K(0, 0) = 500 + base;
  p.camera1.K(1, 2) = 240 + base;
  p.camera0.width = 640, p.camera0.height = 480, p.camera1.width = 320, p.camera1.height = 240;
  p.T_0to1.t = Eigen::Vector3d(base, 0, 1);
  return p;
}

TEST(Collate, PadsToTheLargestSetAndMasks) {
  const PairBatch batch = Collate({Pair(3, 4, 8, 1), Pair(5, 2, 8, 2)});
  const PoseInput& in = batch.input;
  EXPECT_EQ(in.keypoints0.sizes(), (std::vector<int64_t>{2, 5, 2}));
  EXPECT_EQ(in.keypoints1.sizes(), (std::vector<int64_t>{2, 4, 2}));
  EXPECT_EQ(in.descriptors0.sizes(), (std::vector<int64_t>{2, 5, 8}));
  EXPECT_EQ(in.descriptors1.sizes(), (std::vector<int64_t>{2, 4, 8}));
  EXPECT_EQ(in.mask0.sizes(), (std::vector<int64_t>{2, 5}));
  EXPECT_EQ(in.mask0.scalar_type(), torch::kBool);
  EXPECT_TRUE(torch::equal(in.mask0.sum(1), torch::tensor({3, 5}, torch::kLong)));
  EXPECT_TRUE(torch::equal(in.mask1.sum(1), torch::tensor({4, 2}, torch::kLong)));
  // Real rows copied, padded rows zero.
  EXPECT_TRUE(torch::equal(in.keypoints0[0].narrow(0, 0, 3),
                           torch::arange(6, torch::kFloat32).reshape({3, 2}) + 1));
  EXPECT_EQ(in.keypoints0[0].narrow(0, 3, 2).abs().sum().item<float>(), 0.f);
  EXPECT_EQ(in.descriptors1[1].narrow(0, 2, 2).abs().sum().item<float>(), 0.f);
  EXPECT_EQ(in.descriptors1[1][1][0].item<float>(), -2.f);
  EXPECT_FALSE(in.mask1[1][2].item<bool>());
  EXPECT_FALSE(in.bbox0.defined());
}

TEST(Collate, StacksIntrinsicsSizesAndGroundTruth) {
  PairFeatures a = Pair(2, 2, 4, 1), b = Pair(2, 3, 4, 2);
  a.bbox0 = Eigen::Vector4d(1, 2, 30, 40);
  b.bbox0 = Eigen::Vector4d(5, 6, 70, 80);
  const PairBatch batch = Collate({a, b});
  EXPECT_EQ(batch.input.intrinsics0.sizes(), (std::vector<int64_t>{2, 3, 3}));
  EXPECT_FLOAT_EQ(batch.input.intrinsics0[1][0][0].item<float>(), 502.f);
  EXPECT_FLOAT_EQ(batch.input.intrinsics1[0][1][2].item<float>(), 241.f);
  EXPECT_TRUE(torch::equal(batch.input.image_size1[0], torch::tensor({320.f, 240.f})));
  EXPECT_EQ(batch.input.bbox0.sizes(), (std::vector<int64_t>{2, 4}));
  EXPECT_FLOAT_EQ(batch.input.bbox0[1][3].item<float>(), 80.f);
  EXPECT_EQ(batch.rotation.sizes(), (std::vector<int64_t>{2, 3, 3}));
  EXPECT_FLOAT_EQ(batch.translation[1][0].item<float>(), 2.f);
}

TEST(Collate, RefusesInconsistentBatches) {
  EXPECT_THROW(Collate({}), Error);
  EXPECT_THROW(Collate({Pair(2, 2, 4, 1), Pair(2, 2, 8, 1)}), Error);
  PairFeatures boxed = Pair(2, 2, 4, 1);
  boxed.bbox0 = Eigen::Vector4d(0, 0, 1, 1);
  EXPECT_THROW(Collate({boxed, Pair(2, 2, 4, 1)}), Error);
  PairFeatures bad = Pair(2, 2, 4, 1);
  bad.keypoints0 = torch::zeros({2, 3});
  EXPECT_THROW(Collate({bad}), Error);
}

TEST(Collate, TakesTheSampleFields) {
  PairSample s;
  s.view0.camera.K(0, 0) = 7;
  s.view1.camera.width = 11;
  s.bbox0 = Eigen::Vector4d(1, 2, 3, 4);
  s.T_0to1.t = Eigen::Vector3d(1, 2, 3);
  const PairFeatures f = MakePairFeatures(s, torch::zeros({1, 2}), torch::zeros({1, 4}),
                                          torch::zeros({2, 2}), torch::zeros({2, 4}));
  EXPECT_EQ(f.camera0.K(0, 0), 7);
  EXPECT_EQ(f.camera1.width, 11);
  EXPECT_TRUE(f.bbox0.has_value());
  EXPECT_EQ(f.T_0to1.t.z(), 3);
}

}  // namespace
}  // namespace srpose
