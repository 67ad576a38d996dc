// DISK (Tyszkiewicz et al. 2020) as kornia 0.7.1 runs it behind LightGlue's extractor,
// with the released weights (depth-save.pth, epipolar-save.pth through
// scripts/convert_disk.py):
//
//  - a U-Net on RGB in [0, 1]: down blocks of 16, 32, 64, 64, 64 channels (2x average pool,
//    then InstanceNorm (no affine, eps 1e-5), PReLU and a 5x5 conv; the first block is the
//    conv alone), up blocks of 64, 64, 64, 129 (2x bilinear upsampling, half-pixel centres,
//    concatenated with the skip, then norm, PReLU, 5x5 conv). Output channels 0..127 are
//    dense descriptors, channel 128 the detection logit. The input is zero-padded right /
//    bottom to a multiple of 16 and the output cropped back.
//  - detection: a pixel is kept when it is the maximum of its 5x5 window (the window sees
//    -inf outside the image, so border pixels may be kept; on ties the first pixel in
//    row-major order wins) and its logit exceeds detector.threshold. Of those, the ones
//    above the (n+1)-th largest logit are kept (kornia's torch.kthvalue rule: with no more
//    than n candidates the smallest is dropped too), the first n in raster order.
//  - output in RASTER order (by y, then x), not by score; scores are the logits; keypoints
//    are integer pixel centres; descriptors are the dense column there, L2-normalised.
//
// Parameter names are kornia's state dict keys (unet.path_down.0.1.3.weight ...).
#pragma once

#include <torch/nn/module.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/conv.h>

#include <memory>
#include <utility>
#include <vector>

#include "srpose/features/detector.h"

namespace srpose {

// InstanceNorm, PReLU (child "1") and a 5x5 conv (child "3"), kornia's Conv sequence;
// `plain` = the conv alone (the first down block).
class DiskConvImpl : public torch::nn::Module {
 public:
  DiskConvImpl(int in, int out, bool plain);
  torch::Tensor forward(const torch::Tensor& x);

 private:
  torch::nn::PReLU prelu_{nullptr};  // null when plain
  torch::nn::Conv2d conv_{nullptr};
};
TORCH_MODULE(DiskConv);

class DiskNetImpl : public torch::nn::Module {
 public:
  DiskNetImpl();
  // images [B, 3, H, W], H and W multiples of 16 -> [B, 129, H, W].
  torch::Tensor forward(const torch::Tensor& images);

 private:
  std::vector<DiskConv> down_, up_;
};
TORCH_MODULE(DiskNet);

namespace disk {

constexpr int kDescriptorDim = 128;

// The released detection rule above on logits [B, H, W] -> per image (keypoints [N, 2]
// (x, y) float32, their logits [N]), raster order.
std::vector<std::pair<torch::Tensor, torch::Tensor>> SelectKeypoints(const torch::Tensor& logits,
                                                                     int max_keypoints,
                                                                     double threshold);

// FLOPs (2 per multiply-add, convolutions only) of the U-Net on a width x height image,
// padded as the detector pads it.
double ForwardFlops(int width, int height);

}  // namespace disk

// The Detector over DiskNet; `weights` are the 26 tensors of the converted state dict.
std::unique_ptr<Detector> MakeDiskDetector(const DetectorOptions& options,
                                           const TensorMap& weights);

}  // namespace srpose
