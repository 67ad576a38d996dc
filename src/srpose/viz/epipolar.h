// Epipolar lines of a relative pose drawn on an image pair, to judge a predicted pose by eye.
//
// For X1 = R_0to1 X0 + t_0to1, the essential matrix is E = [t_0to1]x R_0to1 and the
// fundamental matrix F = K1^-T E K0^-1, so that x1^T F x0 = 0 for the pixels (x, y, 1) of
// one 3-D point in both images. A keypoint x0 of image 0 has the line l1 = F x0 in image 1
// and a keypoint x1 the line l0 = F^T x1 in image 0 (a x + b y + c = 0).
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "srpose/core/config.h"
#include "srpose/geometry/pose.h"

namespace srpose::viz {

struct EpipolarVizOptions {
  int lines_per_image = 16;  // keypoints of each image whose line is drawn in the other
  int thickness = 1;
  int point_radius = 3;

  template <class V>
  void Visit(V& v) {
    v.Field("lines_per_image", lines_per_image, "epipolar lines drawn from each image");
    v.Field("thickness", thickness, "line thickness (pixels)");
    v.Field("point_radius", point_radius, "keypoint circle radius (pixels)");
  }
  void Check() const;
};

struct EpipolarScene {
  cv::Mat image0, image1;  // any 8/16-bit gray, BGR or BGRA
  Eigen::Matrix3d K0 = Eigen::Matrix3d::Identity(), K1 = Eigen::Matrix3d::Identity();
  geometry::Pose T_0to1;
  std::vector<cv::Point2f> keypoints0, keypoints1;  // original pixels, best first
  // Object task: the box in image 0 and the indices of keypoints0 the model kept (the
  // others are drawn grey); lines are drawn from kept keypoints only.
  std::optional<cv::Vec4d> box0;
  std::vector<int> used0;
};

// Line (a, b, c) clipped to a w x h image; false when it misses the image or is degenerate.
bool ClipLine(const cv::Vec3d& line, const cv::Size& size, cv::Point2d* p, cv::Point2d* q);

// Both images side by side (BGR 8-bit, width w0 + w1, height max(h0, h1)): keypoints as
// circles, the chosen keypoints' epipolar lines in the other image in the same colour,
// and the box. Lines are taken from evenly spaced ranks of the keypoint lists.
cv::Mat DrawEpipolarLines(const EpipolarScene& scene, const EpipolarVizOptions& options = {});

}  // namespace srpose::viz
