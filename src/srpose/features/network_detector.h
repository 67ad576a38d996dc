// What DISK and ALIKED share: the RGB input of the released extractors, strict weight
// loading into a LibTorch module, and the Detect loop (checks, resize rule, flat images,
// one batch per size, keypoints scaled back to the original image).
#pragma once

#include <torch/nn/module.h>

#include <string>
#include <vector>

#include "srpose/core/precision.h"
#include "srpose/features/detector.h"

namespace srpose {
namespace features {

// [3, H, W] float32 RGB on the CPU: gray repeated, BGR(A) reordered (alpha dropped), 8-bit
// values divided by 255.0f (16-bit by 65535.0f) in float32, float images as given. The
// division, not a product with 1 / 255, is what LightGlue's numpy / 255.0 gives in float32.
torch::Tensor ToRgbTensor(const cv::Mat& image);

// Copies `weights` into the module's parameters and buffers, refusing missing, unexpected,
// mis-shaped or mistyped tensors with one message starting with `what`.
void LoadModuleWeights(torch::nn::Module& module, const TensorMap& weights,
                       const std::string& what);

// Gives every 4-D parameter channels-last strides, so that oneDNN's convolutions read and
// write channels-last maps (faster here, and no reorder of full-resolution maps between
// layers). A kernel with one input channel is both layouts at once, which PyTorch resolves
// as NCHW: its strides are set explicitly (the same bytes).
void UseChannelsLastKernels(torch::nn::Module& module);

}  // namespace features

// A detector over a network that reads RGB images: subclasses give the network's output
// for one batch; this class does everything around it.
class RgbNetworkDetector : public Detector {
 public:
  std::vector<Features> Detect(const std::vector<cv::Mat>& images) const override;
  int descriptor_dim() const override { return options_.DescriptorDim(); }
  std::string name() const override { return options_.name; }
  std::string fingerprint() const override { return DeviceFingerprint(fingerprint_, device_); }

 protected:
  // Checks that there are weights (naming `convert_script` otherwise) and the precision
  // (detector.precision: bf16 needs AVX512_BF16 on the CPU), and fingerprints them.
  RgbNetworkDetector(const DetectorOptions& options, const TensorMap& weights,
                     const std::string& convert_script);
  // images [B, 3, h, w] on device() -> per image keypoints [N, 2] (x, y) in pixels of the
  // h x w input, scores [N] and descriptors [N, D], on the CPU; width / height unset.
  virtual std::vector<Features> RunBatch(const torch::Tensor& images) const = 0;

  const DetectorOptions& options() const { return options_; }
  torch::Device device() const { return device_; }
  // Autocast for the dense network of RunBatch (bf16: the convolutions); the keypoint
  // selection and sampling after it read float32 (AtLeastFloat32).
  AutocastState Autocast() const { return AutocastState::For(precision_, device_.type()); }

 private:
  DetectorOptions options_;
  torch::Device device_;
  Precision precision_;
  std::string fingerprint_;
};

}  // namespace srpose
