#include "srpose/eval/qualitative.h"

#include <torch/torch.h>

#include <Eigen/Dense>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/eval/evaluator.h"
#include "srpose/viz/epipolar.h"

namespace srpose::eval {
namespace {

void Label(cv::Mat* image, const std::string& text) {
  cv::putText(*image, text, {10, 24}, cv::FONT_HERSHEY_SIMPLEX, 0.7, cv::Scalar(0, 0, 0), 4,
              cv::LINE_AA);
  cv::putText(*image, text, {10, 24}, cv::FONT_HERSHEY_SIMPLEX, 0.7, cv::Scalar(255, 255, 255), 1,
              cv::LINE_AA);
}

cv::Mat Epipolar(const PairSample& s, const MethodTrace& trace, const geometry::Pose& T_0to1) {
  viz::EpipolarScene scene;
  scene.image0 = ViewImage(s.view0), scene.image1 = ViewImage(s.view1);
  scene.K0 = s.view0.camera.K, scene.K1 = s.view1.camera.K, scene.T_0to1 = T_0to1;
  scene.keypoints0 = trace.keypoints0, scene.keypoints1 = trace.keypoints1;
  if (s.bbox0) scene.box0 = cv::Vec4d((*s.bbox0)[0], (*s.bbox0)[1], (*s.bbox0)[2], (*s.bbox0)[3]);
  return viz::DrawEpipolarLines(scene);
}

void DrawBox(cv::Mat* image1, const PairSample& s, const geometry::Pose& T_0to1,
             const cv::Scalar& colour) {
  const auto corners = ObjectBoxInCamera0(s);
  if (corners.empty() || !geometry::IsFinite(T_0to1)) return;
  std::vector<cv::Point> px;
  for (const auto& X : corners) {
    const Eigen::Vector3d x = s.view1.camera.K * T_0to1(X);
    if (x.z() <= 1e-6) return;
    px.emplace_back(static_cast<int>(x.x() / x.z()), static_cast<int>(x.y() / x.z()));
  }
  // Corner k has bits (x, y, z) = (k & 1, k & 2, k & 4): edges join corners one bit apart.
  for (int a = 0; a < 8; ++a) {
    for (int bit : {1, 2, 4}) {
      if (!(a & bit)) cv::line(*image1, px[a], px[a | bit], colour, 2, cv::LINE_AA);
    }
  }
}

// Side by side views with keypoints coloured by attention mass (SRPose only).
cv::Mat AttentionPanel(const PairSample& s, const MethodTrace& trace) {
  cv::Mat image0 = ViewImage(s.view0).clone(), image1 = ViewImage(s.view1).clone();
  const auto att = trace.attention01.to(torch::kFloat32);  // [M', N]
  const auto sent = att.sum(1), received = att.sum(0);
  auto draw = [](cv::Mat* image, const std::vector<cv::Point2f>& points, const torch::Tensor& index,
                 const torch::Tensor& score) {
    const auto lo = score.min().item<float>(), hi = score.max().item<float>();
    cv::Mat values(1, static_cast<int>(score.size(0)), CV_8U), colours;
    for (int64_t i = 0; i < score.size(0); ++i) {
      values.at<uint8_t>(0, static_cast<int>(i)) =
          static_cast<uint8_t>(255 * (score[i].item<float>() - lo) / std::max(hi - lo, 1e-12f));
    }
    cv::applyColorMap(values, colours, cv::COLORMAP_JET);
    for (int64_t i = 0; i < score.size(0); ++i) {
      const int64_t k = index.defined() ? index[i].item<int64_t>() : i;
      if (k < 0 || k >= static_cast<int64_t>(points.size())) continue;
      const auto c = colours.at<cv::Vec3b>(0, static_cast<int>(i));
      cv::circle(*image, points[k], 3, cv::Scalar(c[0], c[1], c[2]), cv::FILLED, cv::LINE_AA);
    }
  };
  draw(&image0, trace.keypoints0, trace.index0, sent);
  draw(&image1, trace.keypoints1, torch::Tensor(), received);
  cv::Mat panel(std::max(image0.rows, image1.rows), image0.cols + image1.cols, CV_8UC3,
                cv::Scalar::all(0));
  image0.copyTo(panel(cv::Rect(0, 0, image0.cols, image0.rows)));
  image1.copyTo(panel(cv::Rect(image0.cols, 0, image1.cols, image1.rows)));
  Label(&panel, "cross-attention (blue low, red high)");
  return panel;
}

cv::Mat Stack(const std::vector<cv::Mat>& panels) {
  int width = 0, height = 0;
  for (const auto& p : panels) width = std::max(width, p.cols), height += p.rows;
  cv::Mat out(height, width, CV_8UC3, cv::Scalar::all(255));
  int y = 0;
  for (const auto& p : panels) {
    p.copyTo(out(cv::Rect(0, y, p.cols, p.rows)));
    y += p.rows;
  }
  return out;
}

cv::Mat PairPicture(const PairSample& s, const PairResult& r, const MethodTrace& trace) {
  std::vector<cv::Mat> panels;
  if (geometry::IsFinite(r.pose)) {
    cv::Mat pred = Epipolar(s, trace, r.pose);
    char text[160];
    std::snprintf(text, sizeof(text), "%s prediction: rot %.2f deg, t %.2f deg", r.method.c_str(),
                  r.err_rot_deg, r.err_t_deg);
    Label(&pred, text);
    panels.push_back(pred);
  }
  cv::Mat gt = Epipolar(s, trace, r.gt);
  Label(&gt, "ground truth");
  if (s.bbox0 && !s.object_points.empty()) {
    cv::Mat right =
        gt(cv::Rect(s.view0.camera.width, 0, s.view1.camera.width, s.view1.camera.height));
    DrawBox(&right, s, r.gt, cv::Scalar(0, 200, 0));
    if (r.metric_translation) DrawBox(&right, s, r.pose, cv::Scalar(0, 0, 230));
  }
  panels.push_back(gt);
  if (trace.attention01.defined() && trace.attention01.numel() > 0) {
    panels.push_back(AttentionPanel(s, trace));
  }
  return Stack(panels);
}

}  // namespace

std::vector<Eigen::Vector3d> ObjectBoxInCamera0(const PairSample& s) {
  if (!s.bbox0 || s.object_points.empty()) return {};
  Eigen::Vector3d lo = s.object_points[0], hi = lo;
  for (const auto& p : s.object_points) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  const Eigen::Vector4d& b = *s.bbox0;
  const Eigen::Vector2d centre((b[0] + b[2]) / 2, (b[1] + b[3]) / 2);
  double z = 0;
  if (!s.view0.depth.empty()) {
    const int u = std::clamp(static_cast<int>(centre.x()), 0, s.view0.depth.cols - 1);
    const int v = std::clamp(static_cast<int>(centre.y()), 0, s.view0.depth.rows - 1);
    z = s.view0.depth.at<float>(v, u);
  }
  if (!(z > 0)) z = s.view0.camera.K(0, 0) * (hi - lo).maxCoeff() / std::max(1.0, b[2] - b[0]);
  const Eigen::Vector3d middle = z * (s.view0.camera.K.inverse() * centre.homogeneous());
  const Eigen::Vector3d half = (hi - lo) / 2;
  std::vector<Eigen::Vector3d> corners;
  for (int k = 0; k < 8; ++k) {
    corners.push_back(middle + Eigen::Vector3d(k & 1 ? half.x() : -half.x(),
                                               k & 2 ? half.y() : -half.y(),
                                               k & 4 ? half.z() : -half.z()));
  }
  return corners;
}

void WriteQualitative(const std::string& dir, size_t index, const PairSample& sample,
                      const std::vector<std::pair<PairResult, MethodTrace>>& results) {
  const std::string folder = dir + "/qualitative";
  EnsureWritableDir(folder);
  for (const auto& [r, trace] : results) {
    std::vector<uchar> png;
    SRPOSE_CHECK(cv::imencode(".png", PairPicture(sample, r, trace), png),
                 "qualitative: ", "PNG encoding failed for pair ", sample.id);
    char name[64];
    std::snprintf(name, sizeof(name), "/pair%04zu_", index);
    WriteFileAtomic(folder + name + r.method + ".png", std::string(png.begin(), png.end()));
  }
}

}  // namespace srpose::eval
