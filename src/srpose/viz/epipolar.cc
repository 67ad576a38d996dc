#include "srpose/viz/epipolar.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>

#include "srpose/core/error.h"
#include "srpose/geometry/epipolar.h"

namespace srpose::viz {
namespace {

const cv::Scalar kGrey(160, 160, 160);
const cv::Scalar kBoxColour(0, 255, 0);

cv::Mat ToBgr8(const cv::Mat& image) {
  SRPOSE_CHECK(!image.empty(), "viz: empty image");
  cv::Mat value;
  const double scale = image.depth() == CV_16U ? 1.0 / 257 : image.depth() == CV_32F ? 255.0 : 1.0;
  image.convertTo(value, CV_8U, scale);
  cv::Mat bgr;
  if (value.channels() == 1) {
    cv::cvtColor(value, bgr, cv::COLOR_GRAY2BGR);
  } else if (value.channels() == 4) {
    cv::cvtColor(value, bgr, cv::COLOR_BGRA2BGR);
  } else {
    bgr = value;
  }
  return bgr;
}

// n distinct saturated colours (hues spread over the circle).
std::vector<cv::Scalar> Palette(int n) {
  cv::Mat hsv(1, std::max(n, 1), CV_8UC3), bgr;
  for (int i = 0; i < hsv.cols; ++i) {
    hsv.at<cv::Vec3b>(0, i) = cv::Vec3b(static_cast<uchar>(180 * i / hsv.cols), 255, 255);
  }
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  std::vector<cv::Scalar> out;
  for (int i = 0; i < n; ++i) {
    const auto c = bgr.at<cv::Vec3b>(0, i);
    out.emplace_back(c[0], c[1], c[2]);
  }
  return out;
}

// `count` evenly spaced entries of `candidates` (all of them when there are fewer).
std::vector<int> EvenlySpaced(const std::vector<int>& candidates, int count) {
  const int n = static_cast<int>(candidates.size());
  std::vector<int> out;
  for (int k = 0; k < std::min(n, count); ++k)
    out.push_back(candidates[k * n / std::min(n, count)]);
  return out;
}

std::vector<int> Range(size_t n) {
  std::vector<int> out(n);
  for (size_t i = 0; i < n; ++i) out[i] = static_cast<int>(i);
  return out;
}

// Draws the points `chosen` of `from` on `from_roi` and their lines (F maps a point of
// `from` to its line in `to_roi`).
void DrawLines(const std::vector<cv::Point2f>& from, const std::vector<int>& chosen,
               const cv::Matx33d& F, cv::Mat from_roi, cv::Mat to_roi,
               const EpipolarVizOptions& options) {
  const std::vector<cv::Scalar> colours = Palette(static_cast<int>(chosen.size()));
  for (size_t k = 0; k < chosen.size(); ++k) {
    const cv::Point2f& x = from[chosen[k]];
    cv::circle(from_roi, x, options.point_radius, colours[k], options.thickness, cv::LINE_AA);
    cv::Point2d p, q;
    if (ClipLine(F * cv::Vec3d(x.x, x.y, 1), to_roi.size(), &p, &q)) {
      cv::line(to_roi, p, q, colours[k], options.thickness, cv::LINE_AA);
    }
  }
}

}  // namespace

void EpipolarVizOptions::Check() const {
  CheckKey(lines_per_image >= 0 && lines_per_image <= 1000, "lines_per_image", lines_per_image,
           "must be in [0, 1000]");
  CheckKey(thickness >= 1 && thickness <= 20, "thickness", thickness, "must be in [1, 20]");
  CheckKey(point_radius >= 1 && point_radius <= 50, "point_radius", point_radius,
           "must be in [1, 50]");
}

bool ClipLine(const cv::Vec3d& line, const cv::Size& size, cv::Point2d* p, cv::Point2d* q) {
  const double a = line[0], b = line[1], c = line[2];
  if (!(std::isfinite(a) && std::isfinite(b) && std::isfinite(c)) || std::hypot(a, b) < 1e-12) {
    return false;
  }
  const double w = size.width - 1, h = size.height - 1;
  cv::Point2d u, v;
  if (std::abs(b) > std::abs(a)) {
    u = {0, -c / b};
    v = {w, -(c + a * w) / b};
  } else {
    u = {-c / a, 0};
    v = {-(c + b * h) / a, h};
  }
  constexpr double kFar = 1e9;  // keeps the integer clipping below in range
  auto clamp = [&](double z) { return static_cast<int64_t>(std::clamp(z, -kFar, kFar)); };
  cv::Point2l pu(clamp(u.x), clamp(u.y)), pv(clamp(v.x), clamp(v.y));
  if (!cv::clipLine(cv::Size2l(size.width, size.height), pu, pv)) return false;
  *p = cv::Point2d(static_cast<double>(pu.x), static_cast<double>(pu.y));
  *q = cv::Point2d(static_cast<double>(pv.x), static_cast<double>(pv.y));
  return true;
}

cv::Mat DrawEpipolarLines(const EpipolarScene& scene, const EpipolarVizOptions& options) {
  options.Check();
  const cv::Mat a = ToBgr8(scene.image0), b = ToBgr8(scene.image1);
  cv::Mat canvas(std::max(a.rows, b.rows), a.cols + b.cols, CV_8UC3, cv::Scalar::all(0));
  cv::Mat roi0 = canvas(cv::Rect(0, 0, a.cols, a.rows));
  cv::Mat roi1 = canvas(cv::Rect(a.cols, 0, b.cols, b.rows));
  a.copyTo(roi0);
  b.copyTo(roi1);
  for (const auto& x : scene.keypoints0) cv::circle(roi0, x, 1, kGrey, -1);
  for (const auto& x : scene.keypoints1) cv::circle(roi1, x, 1, kGrey, -1);
  const std::vector<int> used0 = scene.used0.empty() ? Range(scene.keypoints0.size()) : scene.used0;
  for (int i : used0) {
    SRPOSE_CHECK(i >= 0 && i < static_cast<int>(scene.keypoints0.size()), "viz: used0 index ", i,
                 " out of range (", scene.keypoints0.size(), " keypoints)");
  }
  if (scene.box0) {
    const cv::Vec4d& box = *scene.box0;
    cv::rectangle(roi0, cv::Point2d(box[0], box[1]), cv::Point2d(box[2], box[3]), kBoxColour,
                  options.thickness + 1);
    for (int i : used0) cv::circle(roi0, scene.keypoints0[i], 2, kBoxColour, -1);
  }
  cv::Matx33d F;  // the lines are drawn in OpenCV's types
  cv::eigen2cv(geometry::FundamentalMatrix(scene.T_0to1, scene.K0, scene.K1), F);
  DrawLines(scene.keypoints0, EvenlySpaced(used0, options.lines_per_image), F, roi0, roi1, options);
  DrawLines(scene.keypoints1, EvenlySpaced(Range(scene.keypoints1.size()), options.lines_per_image),
            F.t(), roi1, roi0, options);
  return canvas;
}

}  // namespace srpose::viz
