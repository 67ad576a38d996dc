// srpose: the public C++ API. Two images, their intrinsics (and, for object checkpoints, a
// box in image 0) in; the relative pose out, with no matching and no RANSAC.
//
//   srpose::PoseEstimator estimator("converted.ckpt");
//   srpose::PoseResult r = estimator.Estimate(image0, srpose::MakeK(fx, fy, cx, cy),
//                                             image1, srpose::MakeK(fx, fy, cx, cy));
//   if (r.valid) use(r.R_0to1, r.t_0to1);  // X1 = R_0to1 X0 + t_0to1 (cam1_from_cam0)
//
// Conventions: K is the 3x3 intrinsic matrix of the ORIGINAL image (last row 0 0 1);
// keypoints are (x, y) pixels of the original image; the box is (x0, y0, x1, y1) pixels,
// inclusive. t_0to1 is in the units of the checkpoint's training ground truth (metres
// except MegaDepth).
//
// Errors: bad input that the caller controls (empty image, image smaller than 8x8, NaN,
// singular or malformed K, a box that is inverted or outside image 0, a detector that
// does not match the checkpoint) throws srpose::Error with one clear message. Outcomes
// that depend on the image content (no keypoints in a view, no keypoint inside the box,
// a non-finite network output) return a PoseResult with valid = false and a reason.
//
// Many pairs: EstimateBatch reads and detects each distinct image once, on a background
// thread that runs ahead of the regressor, and frees it after its last pair; Estimate is
// the same path for one pair.
//
// Thread safety: a PoseEstimator is immutable after construction. Estimate, EstimateBatch
// and EstimateFromFeatures are const and may run concurrently from any number of threads
// on CPU: each call opens its own torch::NoGradGuard (thread-local), the frozen modules
// are only read (no autograd state, no buffers written), and the OpenCV detectors are
// created per call. Concurrent calls share LibTorch's intra-op thread pool; set its size
// once with torch::set_num_threads (the estimator never changes it).
#pragma once

#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "srpose/core/error.h"
#include "srpose/core/precision.h"
#include "srpose/features/options.h"

namespace srpose {

struct Checkpoint;

// K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]].
cv::Matx33d MakeK(double fx, double fy, double cx, double cy);

struct Box {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // pixels of image 0, inclusive
};

// One view's precomputed features (EstimateFromFeatures).
struct ViewFeatures {
  std::vector<cv::Point2f> keypoints;  // (x, y) pixels of the original image
  cv::Mat descriptors;                 // [N, D] CV_32F, D = the checkpoint's descriptor width
  // Optional (0 x 0: unknown); bounds the box check, and is required by checkpoints trained
  // without intrinsic calibration (model.intrinsic_calibration off).
  cv::Size image_size;
};

struct PoseResult {
  bool valid = false;
  std::string reason;  // why the pose is not valid; empty when valid
  cv::Matx33d R_0to1 = cv::Matx33d::eye();
  cv::Vec3d t_0to1 = cv::Vec3d(0, 0, 0);
  int num_keypoints0 = 0;  // detected (or given) keypoints per view
  int num_keypoints1 = 0;
  int num_used0 = 0;     // view-0 keypoints the model used (object task: those in the box)
  bool refused = false;  // EstimateBatch with skip_bad: the pair's input was bad (reason)
  // Reading and detecting the images this pair was the first to need (EstimateBatch: an
  // image shared with an earlier pair costs nothing here; 0 for EstimateFromFeatures).
  double decode_ms = 0;
  double detect_ms = 0;
  double regress_ms = 0;                            // the SRPose forward pass
  std::vector<cv::Point2f> keypoints0, keypoints1;  // original pixels, by descending score
  std::vector<int> used0;  // indices into keypoints0 of the keypoints the model used
  // [num_used0 x num_keypoints1] CV_32F: the last layer's head-averaged cross attention
  // from view 0's used keypoints (rows, in used0's order); only with BatchOptions::attention.
  cv::Mat attention01;
};

// One pair of EstimateBatch.
struct PairRequest {
  // Image files; pairs naming the same file share one read and one detection.
  std::string image0, image1;
  // Optional decoded images used instead of reading the files (image0 / image1 then only
  // key them for sharing: pairs giving the same non-empty key share the first one's).
  cv::Mat pixels0, pixels1;
  cv::Matx33d K0 = cv::Matx33d::eye(), K1 = cv::Matx33d::eye();
  std::optional<Box> box0;  // object checkpoints only
  std::string name;         // names the pair in messages ("" = no prefix)
};

struct BatchOptions {
  // false: the first bad pair (unreadable or tiny image, bad K or box) throws srpose::Error
  // prefixed with its name; true: it gets valid = false, refused = true and the message
  // as reason, and the batch goes on. Errors that are not about the input always throw.
  bool skip_bad = false;
  // Pairs whose images are read and detected ahead of the one being regressed, on one
  // background thread (0: everything in the calling thread, one pair at a time).
  int lookahead = 1;
  bool attention = false;  // fill PoseResult::attention01 (an extra, untimed forward)
  void Check() const;      // throws on a negative lookahead
};

// Detector options to change on the detector a checkpoint records, keeping the rest (its
// name, hence its descriptor width, its weights): e.g. DetectorOverrides().max_keypoints(2048).
// Each call sets one `detector.*` config key; the values are checked as a config's are when
// the estimator is made (srpose::Error naming the key).
class DetectorOverrides {
 public:
  DetectorOverrides& max_keypoints(int n);
  DetectorOverrides& threshold(double score);
  DetectorOverrides& resize(const std::string& wxh_or_none);
  DetectorOverrides& device(const std::string& device);
  DetectorOverrides& precision(const std::string& fp32_or_bf16);
  DetectorOverrides& weights(const std::string& checkpoint);
  // Any key of the config's detector section, its value as YAML text (e.g. "true").
  DetectorOverrides& Set(const std::string& key, const std::string& value);
  const std::vector<std::string>& overrides() const { return overrides_; }  // "detector.k=v"

 private:
  std::vector<std::string> overrides_;
};

class PoseEstimator {
 public:
  // Loads the checkpoint (native, or converted from a released one) and builds the
  // detector it records (the detector options of the run that trained it; for a converted
  // checkpoint the defaults of its `features`), or `detector` when given. The detector must
  // match the checkpoint's features (its `name`, hence its descriptor width); SuperPoint
  // weights are the checkpoint's own when it fine-tuned them (detector.trainable), else
  // detector.weights when set, else the checkpoint's extractor tensors. Throws
  // srpose::Error on any mismatch. `precision` is the regressor's (bf16: autocast, refused
  // on a CPU without AVX512_BF16); the detector's is detector.precision.
  explicit PoseEstimator(const std::string& checkpoint,
                         const std::optional<DetectorOptions>& detector = std::nullopt,
                         Precision precision = Precision::kFp32);
  // The detector the checkpoint records with `overrides` laid over it.
  PoseEstimator(const std::string& checkpoint, const DetectorOverrides& overrides,
                Precision precision = Precision::kFp32);
  // The same from a checkpoint already read (srpose/model/checkpoint.h); `path` names it.
  PoseEstimator(const Checkpoint& checkpoint, const std::string& path,
                const std::optional<DetectorOptions>& detector,
                Precision precision = Precision::kFp32);
  ~PoseEstimator();
  PoseEstimator(PoseEstimator&&) noexcept;
  PoseEstimator& operator=(PoseEstimator&&) noexcept;

  // Detects on both images (any 8/16-bit gray, BGR or BGRA) and regresses the pose.
  // `box0` is required by object checkpoints and refused by scene ones.
  PoseResult Estimate(const cv::Mat& image0, const cv::Matx33d& K0, const cv::Mat& image1,
                      const cv::Matx33d& K1, const std::optional<Box>& box0 = std::nullopt) const;
  // Many pairs (see BatchOptions): results in request order; on_result, when given, sees
  // each one as soon as it is ready, in order, on the calling thread.
  std::vector<PoseResult> EstimateBatch(
      const std::vector<PairRequest>& pairs, const BatchOptions& options = {},
      const std::function<void(size_t index, const PoseResult&)>& on_result = {}) const;
  // The same from given features (e.g. cached ones); keypoints/descriptors are echoed back.
  PoseResult EstimateFromFeatures(const ViewFeatures& view0, const cv::Matx33d& K0,
                                  const ViewFeatures& view1, const cv::Matx33d& K1,
                                  const std::optional<Box>& box0 = std::nullopt) const;

  bool object_task() const;
  int descriptor_dim() const;
  const DetectorOptions& detector_options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace srpose
