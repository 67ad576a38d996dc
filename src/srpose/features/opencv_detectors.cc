#include "srpose/features/opencv_detectors.h"

#include <torch/torch.h>

#include <algorithm>
#include <numeric>
#include <opencv2/features2d.hpp>
#include <tuple>

#include "srpose/core/error.h"

namespace srpose {
namespace features {

torch::Tensor RootSift(const torch::Tensor& descriptors) {
  const auto l1 = descriptors.abs().sum(1, true).clamp_min(1e-12);
  return (descriptors / l1).sqrt();
}

torch::Tensor UnpackOrbBits(const torch::Tensor& bytes) {
  const auto shifts = torch::arange(8, torch::kInt32);
  const auto bits =
      bytes.to(torch::kInt32).unsqueeze(-1).bitwise_right_shift(shifts).bitwise_and(1);
  return (bits.to(torch::kFloat32) * 2 - 1).reshape({bytes.size(0), -1}) / 16.0;
}

}  // namespace features

namespace {

// A total order of distinct keypoints: higher response first, then position, larger size,
// angle and octave (OpenCV's own duplicate removal leaves no two keypoints equal in all).
bool BeforeInSelection(const cv::KeyPoint& a, const cv::KeyPoint& b) {
  return std::make_tuple(-a.response, a.pt.x, a.pt.y, -a.size, a.angle, a.octave) <
         std::make_tuple(-b.response, b.pt.x, b.pt.y, -b.size, b.angle, b.octave);
}

// Keypoints and their descriptors as OpenCV computes them on one 8-bit gray image.
struct RawDetections {
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
};

class OpenCvDetector : public Detector {
 public:
  explicit OpenCvDetector(const DetectorOptions& options) : options_(options) {}

  std::vector<Features> Detect(const std::vector<cv::Mat>& images) const override {
    std::vector<Features> out;
    for (size_t i = 0; i < images.size(); ++i) {
      features::CheckImage(images[i], "image " + std::to_string(i));
      out.push_back(DetectImage(images[i]));
    }
    return out;
  }
  std::string fingerprint() const override { return options_.Fingerprint(); }

 protected:
  virtual RawDetections Compute(const cv::Mat& gray8) const = 0;
  // [N, D] float32 descriptors from OpenCV's rows.
  virtual torch::Tensor Descriptors(const cv::Mat& rows) const = 0;
  const DetectorOptions& options() const { return options_; }

 private:
  Features DetectImage(const cv::Mat& image) const {
    const cv::Mat used = features::ResizeForDetector(image, options_.ResizeTarget());
    cv::Mat gray8;
    features::ToGrayFloat(used).convertTo(gray8, CV_8U, 255.0);
    if (features::IsFlat(gray8)) return features::NoFeatures(descriptor_dim(), image.size());
    const RawDetections raw = Compute(gray8);
    const std::vector<int> order = Select(raw.keypoints, gray8.size());
    const int64_t n = static_cast<int64_t>(order.size());
    auto keypoints = torch::zeros({n, 2});
    auto scores = torch::zeros({n});
    auto rows = torch::zeros({n}, torch::kLong);
    auto kp_at = keypoints.accessor<float, 2>();
    auto score_at = scores.accessor<float, 1>();
    auto row_at = rows.accessor<int64_t, 1>();
    for (int64_t k = 0; k < n; ++k) {
      const cv::KeyPoint& kp = raw.keypoints[order[k]];
      kp_at[k][0] = kp.pt.x;
      kp_at[k][1] = kp.pt.y;
      score_at[k] = kp.response;
      row_at[k] = order[k];
    }
    Features f;
    f.keypoints = features::ScaleToOriginal(keypoints, used.size(), image.size());
    f.scores = scores;
    if (n == 0) return features::NoFeatures(descriptor_dim(), image.size());
    f.descriptors = Descriptors(raw.descriptors).index_select(0, rows).contiguous();
    f.width = image.cols;
    f.height = image.rows;
    return f;
  }

  // Indices of the keypoints kept (threshold, border), by descending response, top k. Ties
  // are broken by position, size, angle and octave, not by OpenCV's output order, so that
  // the kept set depends only on the keypoints found (OpenCV keeps every keypoint tied with
  // the last of its nfeatures, in an order its partial sort leaves).
  std::vector<int> Select(const std::vector<cv::KeyPoint>& keypoints, const cv::Size& size) const {
    const float b = static_cast<float>(options_.border);
    std::vector<int> kept;
    for (int i = 0; i < static_cast<int>(keypoints.size()); ++i) {
      const cv::Point2f& p = keypoints[i].pt;
      if (keypoints[i].response > options_.threshold && p.x >= b && p.y >= b &&
          p.x <= size.width - 1 - b && p.y <= size.height - 1 - b) {
        kept.push_back(i);
      }
    }
    std::sort(kept.begin(), kept.end(),
              [&](int a, int c) { return BeforeInSelection(keypoints[a], keypoints[c]); });
    if (static_cast<int>(kept.size()) > options_.max_keypoints) kept.resize(options_.max_keypoints);
    return kept;
  }

  DetectorOptions options_;
};

class SiftDetector : public OpenCvDetector {
 public:
  using OpenCvDetector::OpenCvDetector;
  int descriptor_dim() const override { return 128; }
  std::string name() const override { return "sift"; }

 protected:
  RawDetections Compute(const cv::Mat& gray8) const override {
    RawDetections raw;
    cv::SIFT::create(options().max_keypoints)
        ->detectAndCompute(gray8, cv::noArray(), raw.keypoints, raw.descriptors);
    return raw;
  }
  torch::Tensor Descriptors(const cv::Mat& rows) const override {
    auto d = torch::from_blob(rows.data, {rows.rows, rows.cols}, torch::kFloat32).clone();
    return options().root_sift ? features::RootSift(d) : d;
  }
};

class OrbDetector : public OpenCvDetector {
 public:
  using OpenCvDetector::OpenCvDetector;
  int descriptor_dim() const override { return 256; }
  std::string name() const override { return "orb"; }

 protected:
  RawDetections Compute(const cv::Mat& gray8) const override {
    RawDetections raw;
    cv::ORB::create(options().max_keypoints)
        ->detectAndCompute(gray8, cv::noArray(), raw.keypoints, raw.descriptors);
    return raw;
  }
  torch::Tensor Descriptors(const cv::Mat& rows) const override {
    const auto bytes = torch::from_blob(rows.data, {rows.rows, rows.cols}, torch::kUInt8);
    return features::UnpackOrbBits(bytes);
  }
};

}  // namespace

std::unique_ptr<Detector> MakeSiftDetector(const DetectorOptions& options) {
  return std::make_unique<SiftDetector>(options);
}

std::unique_ptr<Detector> MakeOrbDetector(const DetectorOptions& options) {
  return std::make_unique<OrbDetector>(options);
}

}  // namespace srpose
