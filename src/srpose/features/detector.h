// The frozen sparse detector interface: images in, keypoints in ORIGINAL pixel
// coordinates, scores and descriptors out.
//
// A detector may run on a resized copy (DetectorOptions::resize, default 640x480, stretched
// without keeping the aspect ratio as the paper does); keypoints are then scaled back by
// (W_orig / W_resized, H_orig / H_resized) with no half-pixel correction (DATASETS.md 3.2).
#pragma once

#include <opencv2/core.hpp>
#include <torch/types.h>

#include <memory>
#include <string>
#include <vector>

#include "srpose/features/options.h"

namespace srpose {

struct Features {
  torch::Tensor keypoints;    // [N, 2] float32 (x, y) pixels of the original image
  torch::Tensor scores;       // [N] float32, sorted descending
  torch::Tensor descriptors;  // [N, D] float32
  int width = 0;              // original image size
  int height = 0;
};

class Detector {
 public:
  virtual ~Detector() = default;
  // Any 8-bit or 16-bit gray / BGR / BGRA image of any size; throws srpose::Error on
  // empty images. An image without texture yields zero keypoints (not an error here).
  virtual std::vector<Features> Detect(const std::vector<cv::Mat>& images) = 0;
  virtual int descriptor_dim() const = 0;
  virtual std::string name() const = 0;
};

}  // namespace srpose
