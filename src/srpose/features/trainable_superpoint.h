// SuperPoint inside the training graph (detector.trainable): images go through the net in
// the batch's forward and the pose loss trains some of its weights.
//
// Keypoint selection (score head, NMS, border, threshold, top-k) is not differentiable: it
// runs without gradients, so the score head (convPa, convPb) never learns and stays frozen.
// Descriptors are sampled bilinearly (docs/MODEL.md "SuperPoint") from a descriptor map that
// carries gradients back to convDa / convDb (descriptor_head) and to the encoder (all).
// Output equals the frozen detector's (MakeSuperPointDetector) for the same weights.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "srpose/features/detector.h"
#include "srpose/features/superpoint.h"

namespace srpose {

class TrainableSuperPoint {
 public:
  // options.trainable picks the trained weights ("none": every weight frozen).
  TrainableSuperPoint(const DetectorOptions& options, const TensorMap& weights);

  // Images of one detection size ready for the net: the non-flat ones stacked into one
  // [n, 1, H, W] float tensor on the CPU (in pinned memory when `pin`, so that the copy to
  // a GPU is asynchronous), which images they are, and every image's original size. It
  // needs no weights, so the loading threads build it ahead of the step.
  struct Stack {
    torch::Tensor images;
    std::vector<size_t> live;  // image i of the batch is images[k] for i = live[k]
    std::vector<cv::Size> originals;
  };
  // Gray float images in the detection frame (CV_32F [0, 1], one size); `originals` are
  // the w, h of each original image.
  static Stack StackImages(const std::vector<cv::Mat>& gray, const std::vector<cv::Size>& originals,
                           bool pin);

  // Features with keypoints scaled to the original sizes. Descriptors carry gradients when
  // grad mode is on and a descriptor weight is trainable. Flat images give no keypoints,
  // as the frozen detector does.
  std::vector<Features> Detect(const Stack& stack) const;
  std::vector<Features> Detect(const std::vector<cv::Mat>& gray,
                               const std::vector<cv::Size>& originals) const {
    return Detect(StackImages(gray, originals, /*pin=*/false));
  }
  // The same on an image batch [B, 1, H, W] of the net's dtype, keypoints in the
  // detection frame (the double-precision gradient tests use this). Each image is its own
  // forward within the batch's graph.
  std::vector<Features> DetectTensor(const torch::Tensor& images) const;

  // The weights the optimizer trains, with their names (conv1a.weight, ...).
  std::vector<std::pair<std::string, torch::Tensor>> TrainableParameters() const;
  TensorMap Weights() const;                   // all 24 tensors, detached, on the CPU
  void LoadWeights(const TensorMap& weights);  // strict, as the constructor
  SuperPointNet& net() { return net_; }
  const DetectorOptions& options() const { return options_; }

 private:
  Features DetectOne(const torch::Tensor& image) const;  // [1, 1, H, W]

  DetectorOptions options_;
  torch::Device device_;
  SuperPointNet net_;
};

// True for parameter `name` (conv1a.weight, ...) under trainable = none / descriptor_head /
// all: the descriptor head, plus the encoder for all; never the score head.
bool IsTrainableSuperPointWeight(const std::string& name, const std::string& trainable);

}  // namespace srpose
