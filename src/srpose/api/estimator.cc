// PoseEstimator: checkpoint + detector loaded once; detection, input checks and the SRPose
// forward pass per call (see srpose/srpose.h for the contract).
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "srpose/api/serving.h"
#include "srpose/core/runtime.h"
#include "srpose/features/detector.h"
#include "srpose/geometry/camera.h"
#include "srpose/model/checkpoint.h"
#include "srpose/model/pose_input.h"
#include "srpose/srpose.h"

namespace srpose {
namespace {

double MsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

void CheckBox(const Box& b, const cv::Size& image_size) {
  SRPOSE_CHECK(
      std::isfinite(b.x0) && std::isfinite(b.y0) && std::isfinite(b.x1) && std::isfinite(b.y1),
      "box0 contains NaN or infinite values");
  SRPOSE_CHECK(b.x0 < b.x1 && b.y0 < b.y1, "box0 (", b.x0, ", ", b.y0, ", ", b.x1, ", ", b.y1,
               ") is inverted or empty: need x0 < x1 and y0 < y1");
  if (image_size.area() == 0) return;
  SRPOSE_CHECK(
      b.x1 >= 0 && b.y1 >= 0 && b.x0 <= image_size.width - 1 && b.y0 <= image_size.height - 1,
      "box0 (", b.x0, ", ", b.y0, ", ", b.x1, ", ", b.y1, ") lies outside image 0 (",
      image_size.width, "x", image_size.height, ")");
}

Eigen::Matrix3d ToEigen(const cv::Matx33d& K) {
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m(r, c) = K(r, c);
  }
  return m;
}

RegressorView View(const Features& f, const cv::Matx33d& K) {
  return {f.keypoints, f.descriptors, ToEigen(K), f.width, f.height};
}

std::vector<cv::Point2f> Points(const torch::Tensor& keypoints) {
  std::vector<cv::Point2f> out(keypoints.size(0));
  const auto kp = keypoints.contiguous();
  const auto at = kp.accessor<float, 2>();
  for (size_t i = 0; i < out.size(); ++i) out[i] = {at[i][0], at[i][1]};
  return out;
}

Features ToFeatures(const ViewFeatures& view, int descriptor_dim, const char* name) {
  const int64_t n = static_cast<int64_t>(view.keypoints.size());
  const cv::Mat& d = view.descriptors;
  SRPOSE_CHECK(n == 0 || (d.type() == CV_32FC1 && d.rows == n && d.cols == descriptor_dim), name,
               ": descriptors must be ", n, " x ", descriptor_dim, " CV_32F, got ", d.rows, " x ",
               d.cols, " (type ", d.type(), ")");
  Features f;
  f.keypoints = torch::empty({n, 2});
  if (n) std::copy_n(&view.keypoints[0].x, 2 * n, f.keypoints.data_ptr<float>());
  f.descriptors = n ? torch::from_blob(d.clone().data, {n, descriptor_dim}, torch::kFloat32).clone()
                    : torch::zeros({0, descriptor_dim});
  f.scores = torch::zeros({n});
  SRPOSE_CHECK(torch::isfinite(f.keypoints).all().item<bool>() &&
                   torch::isfinite(f.descriptors).all().item<bool>(),
               name, ": keypoints or descriptors contain NaN or infinite values");
  f.width = view.image_size.width;
  f.height = view.image_size.height;
  return f;
}

}  // namespace

cv::Matx33d MakeK(double fx, double fy, double cx, double cy) {
  return cv::Matx33d(fx, 0, cx, 0, fy, cy, 0, 0, 1);
}

struct PoseEstimator::Impl {
  DetectorOptions detector_options;
  bool object_task = false;
  int descriptor_dim = 0;
  torch::Device device = torch::kCPU;
  Precision precision = Precision::kFp32;
  SRPose model{nullptr};
  std::unique_ptr<Detector> detector;

  PoseResult Regress(const Features& f0, const Features& f1, const cv::Matx33d& K0,
                     const cv::Matx33d& K1, const std::optional<Box>& box0) const;
  void CheckCall(const cv::Matx33d& K0, const cv::Matx33d& K1, const std::optional<Box>& box0,
                 const cv::Size& size0) const {
    geometry::CheckIntrinsics(ToEigen(K0), "K0");
    geometry::CheckIntrinsics(ToEigen(K1), "K1");
    SRPOSE_CHECK(!object_task || box0, "this is an object-task checkpoint: it needs box0");
    SRPOSE_CHECK(object_task || !box0,
                 "box0 given to a scene-task checkpoint (only object checkpoints take a box)");
    if (box0) CheckBox(*box0, size0);
  }
};

PoseResult PoseEstimator::Impl::Regress(const Features& f0, const Features& f1,
                                        const cv::Matx33d& K0, const cv::Matx33d& K1,
                                        const std::optional<Box>& box0) const {
  PoseResult r;
  r.num_keypoints0 = static_cast<int>(f0.size());
  r.num_keypoints1 = static_cast<int>(f1.size());
  r.keypoints0 = Points(f0.keypoints);
  r.keypoints1 = Points(f1.keypoints);
  for (const auto& [n, which] : {std::pair{r.num_keypoints0, 0}, std::pair{r.num_keypoints1, 1}}) {
    if (n == 0) {
      r.reason = internal::Concat("no keypoints in image ", which, " (flat or textureless?)");
      return r;
    }
  }
  RegressorPair pair{View(f0, K0), View(f1, K1), std::nullopt};
  if (box0) pair.box0 = Eigen::Vector4d(box0->x0, box0->y0, box0->x1, box0->y1);
  SRPOSE_CHECK(model->options().intrinsic_calibration || (f0.width > 0 && f1.width > 0),
               "this checkpoint was trained without intrinsic calibration: it needs the image "
               "sizes (ViewFeatures::image_size of both views)");
  const PoseInput in = MakePoseInput({pair}, device);
  torch::NoGradGuard no_grad;
  const auto start = std::chrono::steady_clock::now();
  const PoseOutput out = ForwardAt(*model.ptr(), in, precision);
  const auto R = out.rotation[0].to(torch::kCPU, torch::kFloat64).contiguous();
  const auto t = out.translation[0].to(torch::kCPU, torch::kFloat64).contiguous();
  r.regress_ms = MsSince(start);
  const auto used = out.index0[0].masked_select(out.valid0[0]).cpu();
  r.used0.assign(used.data_ptr<int64_t>(), used.data_ptr<int64_t>() + used.numel());
  r.num_used0 = static_cast<int>(r.used0.size());
  std::copy_n(R.data_ptr<double>(), 9, r.R_0to1.val);
  std::copy_n(t.data_ptr<double>(), 3, r.t_0to1.val);
  if (r.num_used0 == 0) {
    r.reason = "no keypoint of image 0 lies inside box0";
  } else if (!torch::isfinite(R).all().item<bool>() || !torch::isfinite(t).all().item<bool>()) {
    r.reason = "the model produced a non-finite pose";
  }
  r.valid = r.reason.empty();
  return r;
}

PoseEstimator::PoseEstimator(const std::string& checkpoint,
                             const std::optional<DetectorOptions>& detector, Precision precision)
    : PoseEstimator(LoadCheckpoint(checkpoint), checkpoint, detector, precision) {}

PoseEstimator::PoseEstimator(const Checkpoint& ck, const std::string& path,
                             const std::optional<DetectorOptions>& detector, Precision precision)
    : impl_(std::make_unique<Impl>()) {
  const DetectorOptions options = detector ? *detector : RecordedDetector(ck, path);
  impl_->detector = MakeServingDetector(options, ck, path);
  impl_->detector_options = options;
  impl_->object_task = ck.model.object_task();
  impl_->descriptor_dim = ck.model.descriptor_dim;
  impl_->device = ParseDevice(options.DeviceName());
  CheckPrecision(precision, impl_->device, "precision");
  impl_->precision = precision;
  impl_->model = LoadFrozenModel(ck, path, impl_->device);
}

PoseEstimator::~PoseEstimator() = default;
PoseEstimator::PoseEstimator(PoseEstimator&&) noexcept = default;
PoseEstimator& PoseEstimator::operator=(PoseEstimator&&) noexcept = default;

PoseResult PoseEstimator::Estimate(const cv::Mat& image0, const cv::Matx33d& K0,
                                   const cv::Mat& image1, const cv::Matx33d& K1,
                                   const std::optional<Box>& box0) const {
  features::CheckImage(image0, "image 0");
  features::CheckImage(image1, "image 1");
  impl_->CheckCall(K0, K1, box0, image0.size());
  const auto start = std::chrono::steady_clock::now();
  const std::vector<Features> f = impl_->detector->Detect({image0, image1});
  const double detect_ms = MsSince(start);
  PoseResult r = impl_->Regress(f[0], f[1], K0, K1, box0);
  r.detect_ms = detect_ms;
  return r;
}

PoseResult PoseEstimator::EstimateFromFeatures(const ViewFeatures& view0, const cv::Matx33d& K0,
                                               const ViewFeatures& view1, const cv::Matx33d& K1,
                                               const std::optional<Box>& box0) const {
  impl_->CheckCall(K0, K1, box0, view0.image_size);
  const Features f0 = ToFeatures(view0, impl_->descriptor_dim, "view 0");
  const Features f1 = ToFeatures(view1, impl_->descriptor_dim, "view 1");
  return impl_->Regress(f0, f1, K0, K1, box0);
}

bool PoseEstimator::object_task() const { return impl_->object_task; }
int PoseEstimator::descriptor_dim() const { return impl_->descriptor_dim; }
const DetectorOptions& PoseEstimator::detector_options() const { return impl_->detector_options; }

}  // namespace srpose
