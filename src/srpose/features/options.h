// Options of the sparse detector (config section `detector`).
#pragma once

#include <string>
#include <utility>

namespace srpose {

struct DetectorOptions {
  std::string name = "superpoint";
  // 1024 for training, 2048 for evaluation in the paper.
  int max_keypoints = 1024;
  // Minimum score (SuperPoint probability, SIFT / ORB response); SRPose uses 0.
  double threshold = 0.0;
  int nms_radius = 4;  // SuperPoint only; SIFT and ORB do their own suppression
  int border = 4;      // keypoints closer than this to an image border are dropped
  // "WxH" (default 640x480 as the paper) or "none" to detect on the image as it is.
  std::string resize = "640x480";
  bool root_sift = false;
  // Weights: an srpose checkpoint with extractor tensors; empty = the model checkpoint's.
  std::string weights;
  std::string device = "cpu";
  // End to end training (srpose train): the SuperPoint weights the pose loss trains.
  // none keeps the detector frozen, as the paper does, and its features cached.
  std::string trainable = "none";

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
    v.Choice("trainable", trainable, {"none", "descriptor_head", "all"},
             "train SuperPoint with the pose loss: none (frozen, cached features), "
             "descriptor_head (convDa, convDb) or all (encoder too; scores stay frozen)");
  }
  void Check() const;
  // Parsed resize target; {0, 0} for "none".
  std::pair<int, int> ResizeTarget() const;
  // superpoint 256, sift 128, orb 256 (its 256 bits unpacked to +-1/16, so that the cosine
  // of two ORB descriptors is 1 - 2 hamming / 256).
  int DescriptorDim() const { return name == "sift" ? 128 : 256; }
  // The fields that change the detector's output as one string (device, trainable and the
  // weights path left out: a detector adds a hash of the weights themselves); the cache keys on it.
  std::string Fingerprint() const;
};

}  // namespace srpose
