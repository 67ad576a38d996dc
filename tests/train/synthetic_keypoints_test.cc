// Keypoint-level synthetic pairs: deterministic, geometrically exact, and the descriptor
// structure options give the statistics they promise.
#include "srpose/train/synthetic_keypoints.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <Eigen/LU>

#include "srpose/core/error.h"
#include "testing/testing.h"

namespace srpose {
namespace {

SyntheticKeypointOptions Exact() {
  SyntheticKeypointOptions o;
  o.num_keypoints = 64;
  o.num_points = 80;
  o.outlier_fraction = 0;
  o.pixel_noise = 0;
  o.descriptor_noise = 0;
  return o;
}

Eigen::Matrix3d Skew(const Eigen::Vector3d& t) {
  Eigen::Matrix3d s;
  s << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  return s;
}

// Cosines between every view-0 and view-1 descriptor [M, N].
torch::Tensor Cosines(const PairFeatures& p) { return p.descriptors0.matmul(p.descriptors1.t()); }

TEST(SyntheticKeypoints, PairsAreAPureFunctionOfSeedSplitAndIndex) {
  const auto o = Exact();
  const auto a = MakeSyntheticKeypointPair(o, "train", 3),
             b = MakeSyntheticKeypointPair(o, "train", 3);
  EXPECT_TRUE(torch::equal(a.keypoints0, b.keypoints0));
  EXPECT_TRUE(torch::equal(a.descriptors1, b.descriptors1));
  EXPECT_TRUE(a.T_0to1.R.isApprox(b.T_0to1.R));
  const auto c = MakeSyntheticKeypointPair(o, "val", 3);
  EXPECT_FALSE(torch::equal(a.keypoints0, c.keypoints0));
}

// A noiseless match (cosine 1) of two views lies on the epipolar line of the true pose.
TEST(SyntheticKeypoints, ExactMatchesSatisfyTheEpipolarConstraint) {
  const auto o = Exact();
  for (size_t index = 0; index < 5; ++index) {
    const auto p = MakeSyntheticKeypointPair(o, "train", index);
    ASSERT_NEAR((p.T_0to1.R.transpose() * p.T_0to1.R - Eigen::Matrix3d::Identity()).norm(), 0,
                1e-9);
    EXPECT_NE(p.camera0.width, p.camera1.width);  // every camera draws its own image size
    const Eigen::Matrix3d E = Skew(p.T_0to1.t) * p.T_0to1.R;
    const auto cos = Cosines(p);
    const auto best = cos.max(1);
    const auto value = std::get<0>(best), column = std::get<1>(best);
    int matches = 0;
    for (int64_t i = 0; i < cos.size(0); ++i) {
      if (value[i].item<float>() < 1 - 1e-5) continue;
      const int64_t j = column[i].item<int64_t>();
      // Points projecting into the last pixel column / row are clamped to it.
      if (p.keypoints1[j][0].item<float>() >= p.camera1.width - 1 ||
          p.keypoints1[j][1].item<float>() >= p.camera1.height - 1 ||
          p.keypoints0[i][0].item<float>() >= p.camera0.width - 1 ||
          p.keypoints0[i][1].item<float>() >= p.camera0.height - 1)
        continue;
      const Eigen::Vector3d x0 =
          p.camera0.K.inverse() *
          Eigen::Vector3d(p.keypoints0[i][0].item<float>(), p.keypoints0[i][1].item<float>(), 1);
      const Eigen::Vector3d x1 =
          p.camera1.K.inverse() *
          Eigen::Vector3d(p.keypoints1[j][0].item<float>(), p.keypoints1[j][1].item<float>(), 1);
      EXPECT_NEAR(x1.dot(E * x0) / (x1.norm() * x0.norm()), 0, 1e-5)
          << "pair " << index << " keypoint " << i;
      ++matches;
    }
    EXPECT_GE(matches, 16) << "pair " << index;
  }
}

TEST(SyntheticKeypoints, SharedOffsetRaisesTheCosineOfUnrelatedDescriptors) {
  auto o = Exact();
  o.num_points = 400;  // most keypoint pairs are unrelated points
  const double plain = Cosines(MakeSyntheticKeypointPair(o, "train", 0)).median().item<double>();
  o.descriptor_offset = 0.9;
  const auto pair = MakeSyntheticKeypointPair(o, "train", 0);
  const double offset = Cosines(pair).median().item<double>();
  EXPECT_NEAR(plain, 0, 0.05);
  EXPECT_NEAR(offset, 0.81 / 1.81, 0.05);  // a^2 / (1 + a^2) for unit parts
  EXPECT_LT((pair.descriptors0.norm(2, 1) - 1).abs().max().item<double>(), 1e-5);
}

// With prototypes, every descriptor has many look-alikes in the other view (repeated
// texture); without, only its own match.
TEST(SyntheticKeypoints, ClustersMakeDescriptorsLookAlike) {
  auto o = Exact();
  auto look_alikes = [&] {
    const auto cos = Cosines(MakeSyntheticKeypointPair(o, "train", 1));
    return (cos > 0.9).sum(1).to(torch::kFloat64).mean().item<double>();
  };
  EXPECT_LT(look_alikes(), 1.5);
  o.descriptor_clusters = 4;
  o.cluster_spread = 0.2;
  EXPECT_GT(look_alikes(), 0.5 * o.num_keypoints / o.descriptor_clusters);
}

TEST(SyntheticKeypoints, StructureOptionsAreRangeChecked) {
  auto o = Exact();
  o.descriptor_clusters = -1;
  EXPECT_THROW(o.Check(), Error);
  o = Exact();
  o.cluster_spread = 0;
  EXPECT_THROW(o.Check(), Error);
  o = Exact();
  o.descriptor_offset = std::nan("");
  EXPECT_THROW(o.Check(), Error);
}

}  // namespace
}  // namespace srpose
