// The frozen sparse detector interface: images in, keypoints in ORIGINAL pixel
// coordinates, scores and descriptors out.
//
// A detector may run on a resized copy (DetectorOptions::resize, default 640x480, stretched
// without keeping the aspect ratio as the paper does, cv::resize INTER_LINEAR on the image
// as given); keypoints are then scaled back by (W_orig / W_resized, H_orig / H_resized) with
// no half-pixel correction (docs/DATA.md 3.2). An image already at the target size is used
// as it is.
//
// Image conversion (docs/MODEL.md "SuperPoint"): 8-bit values / 255, 16-bit / 65535, float as
// given; colour is BGR (BGRA: alpha dropped) and grey = 0.299 R + 0.587 G + 0.114 B in
// float32. SIFT and ORB see that grey image rounded back to 8 bits. DISK and ALIKED see
// RGB (grey repeated three times), each value divided by 255 (65535) in float32.
//
// Thread safety: Detect is const and keeps no state between calls, so one detector serves
// concurrent callers (SuperPoint runs its frozen modules under a per-call NoGradGuard;
// SIFT / ORB create their OpenCV object per call).
#pragma once

#include <torch/types.h>

#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "srpose/core/checkpoint_file.h"
#include "srpose/features/options.h"

namespace srpose {

struct Features {
  torch::Tensor keypoints;  // [N, 2] float32 (x, y) pixels of the original image
  // [N] float32, sorted descending; DISK keeps kornia's raster order (by y, then x), ALIKED
  // the order of its integer maxima's scores (its scores are sampled at the refined points).
  torch::Tensor scores;
  torch::Tensor descriptors;  // [N, D] float32
  int width = 0;              // original image size
  int height = 0;

  int64_t size() const { return keypoints.defined() ? keypoints.size(0) : 0; }
};

class Detector {
 public:
  virtual ~Detector() = default;
  // Any 8-bit or 16-bit (or float in [0, 1]) gray / BGR / BGRA image of at least 8 x 8
  // pixels; throws srpose::Error otherwise, naming the image index. A flat image (one
  // value everywhere) yields zero keypoints, not an error. Images that share a size after
  // the resize run as one batch.
  virtual std::vector<Features> Detect(const std::vector<cv::Mat>& images) const = 0;
  Features DetectOne(const cv::Mat& image) const { return Detect({image}).front(); }
  virtual int descriptor_dim() const = 0;
  virtual std::string name() const = 0;
  // Identifies the output: the options' Fingerprint plus a hash of the weights.
  virtual std::string fingerprint() const = 0;
};

// A network detector's fingerprint on `device`: on CUDA the float32 precision in force
// (TF32 or IEEE, process-wide in LibTorch: core/precision.h) changes its output, so it is
// part of the fingerprint there; elsewhere the fingerprint is as given.
std::string DeviceFingerprint(const std::string& fingerprint, const torch::Device& device);

// superpoint, disk or aliked (each needs its `weights`: the extractor tensors of a file from
// scripts/convert_superpoint.py, convert_disk.py or convert_aliked.py), sift or orb.
// options.Check() is called first.
std::unique_ptr<Detector> MakeDetector(const DetectorOptions& options, const TensorMap& weights);

// The `extractor` tensors of an srpose checkpoint: a converted released checkpoint, a
// native one, or an extractor-only file from scripts/convert_superpoint.py. Throws naming
// the file when it has none.
TensorMap LoadExtractorWeights(const std::string& path);

// Weights (SuperPoint, DISK or ALIKED) for a detector serving a model checkpoint (`checkpoint`
// names it): the checkpoint's extractor when it was fine-tuned end to end (detector.trainable),
// which wins over `weights_path` (a notice says so); else the file `weights_path` when set; else
// the checkpoint's extractor (may be empty).
TensorMap ChooseSuperPointWeights(const TensorMap& checkpoint_extractor, bool fine_tuned,
                                  const std::string& weights_path, const std::string& checkpoint);

// Checkpoint::features of a model trained on keypoint-level synthetic pairs: no detector
// made its features, so any detector of its descriptor width may serve it.
inline constexpr const char* kKeypointLevelFeatures = "synthetic_keypoints";

// The one rule for serving a model checkpoint (file `checkpoint`, trained on
// `trained_features` of width `descriptor_dim`) with `detector`: the detector it was
// trained on, or any detector for a keypoint-level model, and the descriptor widths equal.
// Throws naming the checkpoint and what to set otherwise.
void CheckDetectorServesCheckpoint(const DetectorOptions& detector,
                                   const std::string& trained_features, int descriptor_dim,
                                   const std::string& checkpoint);

// Reads an image file as stored (cv::IMREAD_UNCHANGED: gray, BGR, BGRA, 16-bit kept);
// throws srpose::Error naming the file when it is missing, empty or not an image.
cv::Mat ReadImage(const std::string& path);

namespace features {

// Throws unless `image` is a non-empty 8U / 16U / 32F image with 1, 3 or 4 channels and at
// least 8 x 8 pixels; `what` names it in the message ("image 0").
void CheckImage(const cv::Mat& image, const std::string& what);
// The image the detector runs on: resized to `target` (w, h) unless {0, 0} or already there.
cv::Mat ResizeForDetector(const cv::Mat& image, std::pair<int, int> target);
// CV_32F single channel in [0, 1] (conversion rules above).
cv::Mat ToGrayFloat(const cv::Mat& image);
// True when every pixel of a gray image has the same value: detectors then return no
// keypoints (SuperPoint would otherwise tile a flat image with equal-score maxima).
bool IsFlat(const cv::Mat& gray);
// Zero keypoints ([0, 2], [0], [0, dim]) of a w x h image.
Features NoFeatures(int descriptor_dim, const cv::Size& size);
// The keypoints as OpenCV points (any device or floating dtype), for drawing and RANSAC.
std::vector<cv::Point2f> ToPoints(const Features& f);
// Keypoints [N, 2] from the detection frame (w, h = `used`) back to the original image.
torch::Tensor ScaleToOriginal(const torch::Tensor& keypoints, const cv::Size& used,
                              const cv::Size& original);
// 64-bit FNV-1a of a byte string, as 16 hex digits (stable across runs and machines).
std::string HashHex(const std::string& bytes);
// Hash of named tensors (names, dtypes, shapes and bytes).
std::string HashTensors(const TensorMap& tensors);

}  // namespace features
}  // namespace srpose
