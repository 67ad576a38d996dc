// Options of the frozen sparse detector (config section `detector`).
#pragma once

#include <string>

#include "srpose/core/config.h"

namespace srpose {

struct DetectorOptions {
  std::string name = "superpoint";
  // 1024 for training, 2048 for evaluation in the paper.
  int max_keypoints = 1024;
  double threshold = 0.0;  // SuperPoint score threshold (SRPose uses 0)
  int nms_radius = 4;
  int border = 4;
  // "WxH" (default 640x480 as the paper) or "none" to detect on the image as it is.
  std::string resize = "640x480";
  bool root_sift = false;
  // Weights: an srpose checkpoint with extractor tensors; empty = the model checkpoint's.
  std::string weights;
  std::string device = "cpu";

  template <class V>
  void Visit(V& v) {
    v.Choice("name", name, {"superpoint", "sift", "orb"}, "detector");
    v.Field("max_keypoints", max_keypoints, "keypoints kept per image (top-k by score)");
    v.Field("threshold", threshold, "minimum detection score");
    v.Field("nms_radius", nms_radius, "non-maximum suppression radius (pixels)");
    v.Field("border", border, "pixels removed at each border");
    v.Field("resize", resize, "WxH to detect on a resized copy, or none");
    v.Field("root_sift", root_sift, "SIFT: RootSIFT descriptors");
    v.Field("weights", weights, "checkpoint with SuperPoint weights (default: the model's)");
    v.Field("device", device, "cpu, cuda or cuda:N");
  }
  void Check() const;
  // Parsed resize target; {0, 0} for "none".
  std::pair<int, int> ResizeTarget() const;
  int DescriptorDim() const { return name == "superpoint" ? 256 : name == "sift" ? 128 : 32; }
};

}  // namespace srpose
