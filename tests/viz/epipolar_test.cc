// Epipolar drawing: F from a pose satisfies x1^T F x0 = 0 on projected points, lines are
// clipped to the image, and the picture has both images side by side.
#include "srpose/viz/epipolar.h"

#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <random>

#include "testing/testing.h"

namespace srpose::viz {
namespace {

cv::Matx33d RotationAbout(const cv::Vec3d& axis_angle) {
  cv::Matx33d R;
  cv::Rodrigues(axis_angle, R);
  return R;
}

TEST(FundamentalFromPose, ProjectionsOfOnePointSatisfyTheEpipolarConstraint) {
  std::mt19937_64 rng(testing::TestSeed());
  std::uniform_real_distribution<double> u(-1, 1);
  const cv::Matx33d K0(500, 0, 320, 0, 510, 240, 0, 0, 1), K1(450, 0, 300, 0, 455, 250, 0, 0, 1);
  const cv::Matx33d R_0to1 = RotationAbout({0.1, -0.2, 0.05});
  const cv::Vec3d t_0to1(0.3, -0.1, 0.05);
  const cv::Matx33d F = FundamentalFromPose(K0, K1, R_0to1, t_0to1);
  for (int i = 0; i < 20; ++i) {
    const cv::Vec3d X0(u(rng), u(rng), 3 + u(rng));
    const cv::Vec3d X1 = R_0to1 * X0 + t_0to1;
    const cv::Vec3d x0 = K0 * (X0 / X0[2]), x1 = K1 * (X1 / X1[2]);
    const cv::Vec3d line1 = F * x0;
    // Distance in pixels from x1 to the epipolar line of x0.
    EXPECT_LT(std::abs(x1.dot(line1)) / std::hypot(line1[0], line1[1]), 1e-9);
  }
}

TEST(ClipLine, KeepsTheSegmentInsideTheImageAndRejectsMisses) {
  cv::Point2d p, q;
  ASSERT_TRUE(ClipLine({0, 1, -50}, {200, 100}, &p, &q));  // y = 50
  EXPECT_EQ(p.y, 50);
  EXPECT_EQ(q.y, 50);
  EXPECT_EQ(std::min(p.x, q.x), 0);
  EXPECT_EQ(std::max(p.x, q.x), 199);
  EXPECT_FALSE(ClipLine({0, 1, -500}, {200, 100}, &p, &q));  // y = 500: below the image
  EXPECT_FALSE(ClipLine({0, 0, 1}, {200, 100}, &p, &q));     // degenerate
  EXPECT_FALSE(ClipLine({NAN, 1, 0}, {200, 100}, &p, &q));
  ASSERT_TRUE(ClipLine({1, -1, 0}, {100, 100}, &p, &q));  // the diagonal y = x
  EXPECT_EQ(p.x, p.y);
  EXPECT_EQ(q.x, q.y);
}

TEST(DrawEpipolarLines, PutsBothImagesSideBySideAndDrawsOnThem) {
  const cv::Mat a(120, 160, CV_8UC1, cv::Scalar(0)), b(100, 90, CV_16UC3, cv::Scalar(0, 0, 0));
  EpipolarScene scene;
  scene.image0 = a;
  scene.image1 = b;
  scene.K0 = scene.K1 = cv::Matx33d(100, 0, 80, 0, 100, 60, 0, 0, 1);
  scene.t_0to1 = {1, 0, 0};  // sideways motion: horizontal epipolar lines
  scene.keypoints0 = {{40, 30}, {120, 90}};
  scene.keypoints1 = {{20, 50}};
  scene.box0 = cv::Vec4d(10, 10, 100, 100);
  scene.used0 = {0};
  const cv::Mat out = DrawEpipolarLines(scene);
  ASSERT_EQ(out.size(), cv::Size(250, 120));
  ASSERT_EQ(out.type(), CV_8UC3);
  // The line of keypoint 0 (y = 30) crosses image 1; below image 1 stays black padding.
  EXPECT_GT(cv::countNonZero(out(cv::Rect(160, 29, 90, 3)).reshape(1)), 0);
  EXPECT_EQ(cv::countNonZero(out(cv::Rect(160, 100, 90, 20)).reshape(1)), 0);
  scene.used0 = {5};
  EXPECT_THROW(DrawEpipolarLines(scene), Error);
  EpipolarVizOptions bad;
  bad.thickness = 0;
  EXPECT_THROW(bad.Check(), ConfigError);
}

}  // namespace
}  // namespace srpose::viz
