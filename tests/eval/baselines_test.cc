#include "srpose/eval/baselines.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <random>
#include <thread>

#include "srpose/geometry/pose_error.h"
#include "testing/testing.h"

namespace srpose::eval {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Points in front of camera 0 (z in [2, 6] m) seen by a camera 1 moved by (R, t).
struct SyntheticPair {
  Eigen::Matrix3d K0, K1, R;
  Eigen::Vector3d t;
  std::vector<Eigen::Vector3d> X0;
  std::vector<Eigen::Vector2d> x0, x1;
};

Eigen::Vector2d Project(const Eigen::Matrix3d& K, const Eigen::Vector3d& X) {
  return (K * X).hnormalized();
}

SyntheticPair MakePair(std::mt19937_64* rng, int n, double noise_px) {
  SyntheticPair p;
  p.K0 << 500, 0, 320, 0, 510, 240, 0, 0, 1;
  p.K1 << 600, 0, 300, 0, 600, 250, 0, 0, 1;
  p.R = Eigen::AngleAxisd(15 * kPi / 180, Eigen::Vector3d(0.2, 1, 0.1).normalized())
            .toRotationMatrix();
  p.t = Eigen::Vector3d(-0.8, 0.1, 0.2);
  std::uniform_real_distribution<double> u(-1, 1), z(2, 6);
  std::normal_distribution<double> noise(0, noise_px);
  while (static_cast<int>(p.X0.size()) < n) {
    const double depth = z(*rng);
    const Eigen::Vector3d X(u(*rng) * depth * 0.6, u(*rng) * depth * 0.45, depth);
    const Eigen::Vector3d X1 = p.R * X + p.t;
    if (X1.z() < 0.5) continue;
    p.X0.push_back(X);
    p.x0.push_back(Project(p.K0, X) + Eigen::Vector2d(noise(*rng), noise(*rng)));
    p.x1.push_back(Project(p.K1, X1) + Eigen::Vector2d(noise(*rng), noise(*rng)));
  }
  return p;
}

TEST(MutualNearestNeighbours, FindsPermutedDescriptorsAndDropsAmbiguousOnes) {
  const auto d0 = torch::nn::functional::normalize(
      torch::randn({50, 32}), torch::nn::functional::NormalizeFuncOptions().dim(1));
  const auto perm = torch::randperm(50);
  const auto d1 = d0.index_select(0, perm) + 0.01 * torch::randn({50, 32});
  const auto matches = MutualNearestNeighbours(d0, d1);
  ASSERT_EQ(matches.size(), 50u);
  for (const auto& [i, j] : matches) EXPECT_EQ(perm[j].item<int64_t>(), i);
  // Two identical candidates in view 1: the ratio test (0.8) rejects row 0's match.
  auto dup = d1.clone();
  const int64_t j0 = std::find_if(matches.begin(), matches.end(), [](const auto& m) {
                       return m.first == 0;
                     })->second;
  const int64_t other = (j0 + 1) % 50;
  dup[other] = dup[j0];
  const auto strict = MutualNearestNeighbours(d0, dup, 0.8);
  for (const auto& m : strict) EXPECT_NE(m.first, 0);
  EXPECT_TRUE(MutualNearestNeighbours(d0, torch::zeros({0, 32})).empty());
}

TEST(EssentialPose, RecoversAKnownPoseWithOutliers) {
  std::mt19937_64 rng(testing::TestSeed());
  SyntheticPair p = MakePair(&rng, 300, 0.3);
  std::uniform_real_distribution<double> px(0, 600);
  for (int i = 0; i < 60; ++i) p.x1[i] = Eigen::Vector2d(px(rng), px(rng) * 0.8);  // 20% outliers
  EssentialOptions options;
  options.seed = 7;
  const PoseEstimate e = EstimateEssentialPose(p.x0, p.x1, p.K0, p.K1, options);
  ASSERT_TRUE(e.ok);
  const auto err = geometry::PoseErrorB(e.pose, {p.R, p.t});
  EXPECT_LT(err.rot_deg, 2.0);
  EXPECT_LT(err.t_deg, 2.0);
  EXPECT_NEAR(e.pose.t.norm(), 1.0, 1e-6);  // unit direction only
  // 240 true correspondences with 0.3 px noise per view: the epipolar residual has a spread
  // of ~0.42 px, so ~77% (~185) fall under 0.5 px; the 60 random ones almost never do.
  EXPECT_GT(e.inliers, 150);
  EXPECT_LE(e.inliers, 250);
  // Same seed, same answer.
  const PoseEstimate again = EstimateEssentialPose(p.x0, p.x1, p.K0, p.K1, options);
  EXPECT_EQ(again.inliers, e.inliers);
  EXPECT_TRUE(again.pose.R.isApprox(e.pose.R));
}

// The sift-ransac rows must not move with what else used OpenCV's per-thread RNG, with
// the thread a pair runs on or with OpenCV's thread count: the same input, bit for bit.
TEST(EssentialPose, SameAnswerWhateverTheRngStateThreadAndThreadCount) {
  std::mt19937_64 rng(testing::TestSeed());
  SyntheticPair p = MakePair(&rng, 300, 0.3);
  std::uniform_real_distribution<double> px(0, 600);
  for (int i = 0; i < 90; ++i) p.x1[i] = Eigen::Vector2d(px(rng), px(rng) * 0.8);  // 30% outliers
  const auto estimate = [&] { return EstimateEssentialPose(p.x0, p.x1, p.K0, p.K1, {}); };
  const PoseEstimate first = estimate();
  ASSERT_TRUE(first.ok);
  std::vector<PoseEstimate> others;
  for (int k = 0; k < 10; ++k) cv::theRNG().next();
  others.push_back(estimate());
  std::thread([&] { others.push_back(estimate()); }).join();
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  others.push_back(estimate());
  cv::setNumThreads(threads);
  for (const PoseEstimate& e : others) {
    EXPECT_EQ(e.pose.R, first.pose.R);
    EXPECT_EQ(e.pose.t, first.pose.t);
    EXPECT_EQ(e.inlier_mask, first.inlier_mask);
  }
}

TEST(EssentialPose, TooFewPointsFail) {
  std::mt19937_64 rng(testing::TestSeed());
  const SyntheticPair p = MakePair(&rng, 4, 0.0);
  EXPECT_FALSE(EstimateEssentialPose(p.x0, p.x1, p.K0, p.K1, {}).ok);
}

TEST(ProcrustesPose, MetricPoseFromDepthWithOutliers) {
  std::mt19937_64 rng(testing::TestSeed());
  const SyntheticPair p = MakePair(&rng, 100, 0.0);
  std::vector<Eigen::Vector3d> X1;
  std::normal_distribution<double> noise(0, 0.001);
  for (const auto& X : p.X0)
    X1.push_back(p.R * X + p.t + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  for (int i = 0; i < 30; ++i) X1[i] += Eigen::Vector3d(0.5, -0.3, 0.2);
  ProcrustesOptions options;
  options.seed = 3;
  const PoseEstimate e = EstimateProcrustesPose(p.X0, X1, options);
  ASSERT_TRUE(e.ok);
  EXPECT_EQ(e.inliers, 70);
  EXPECT_LT(geometry::PoseErrorB(e.pose, {p.R, p.t}).rot_deg, 0.2);
  EXPECT_LT((e.pose.t - p.t).norm(), 0.005);  // metric, not a direction
  EXPECT_NEAR(e.pose.R.determinant(), 1.0, 1e-9);
}

TEST(Backproject, InvertsTheProjection) {
  Eigen::Matrix3d K;
  K << 500, 0, 320, 0, 500, 240, 0, 0, 1;
  cv::Mat depth(480, 640, CV_32F, cv::Scalar(2.0f));
  Eigen::Vector3d X;
  ASSERT_TRUE(Backproject(depth, K, {420, 240}, &X));
  // u = 500 x / z + 320 -> x = (420 - 320) * 2 / 500 = 0.4.
  EXPECT_NEAR(X.x(), 0.4, 1e-12);
  EXPECT_NEAR(X.z(), 2.0, 1e-12);
  EXPECT_FALSE(Backproject(depth, K, {-5, 10}, &X));
  depth.at<float>(10, 10) = 0;
  EXPECT_FALSE(Backproject(depth, K, {10, 10}, &X));
}

}  // namespace
}  // namespace srpose::eval
