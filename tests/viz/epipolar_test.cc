// Epipolar drawing: lines are clipped to the image, and the picture has both images side by
// side (F itself: tests/geometry/epipolar_test.cc).
#include "srpose/viz/epipolar.h"

#include <gtest/gtest.h>

#include "srpose/core/error.h"
#include "srpose/geometry/camera.h"

namespace srpose::viz {
namespace {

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
  scene.K0 = scene.K1 = geometry::MakeK(100, 100, 80, 60);
  scene.T_0to1.t = {1, 0, 0};  // sideways motion: horizontal epipolar lines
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
