// ALIKED (Zhao et al. 2023) as LightGlue's aliked.py runs it, with the released weights
// (aliked-t16.pth, -n16, -n16rot, -n32 through scripts/convert_aliked.py):
//
//  - encoder on RGB in [0, 1], replicate-padded to a multiple of 32 (half the padding
//    top / left, the rest bottom / right): block1 two 3x3 convs (c1), block2 a residual
//    block (c2) after a 2x average pool, blocks 3 and 4 residual blocks of deformable 3x3
//    convs (c3, c4) after 4x pools; every conv is followed by BatchNorm (eval) and SELU,
//    the residual blocks add a 1x1 projection (with bias) of their input before the last
//    SELU. Deformable conv = torchvision's deform_conv2d: tap k of the 3x3 kernel reads
//    the input bilinearly (zero outside) at the tap's position plus (dy, dx) = offset
//    channels (2k, 2k + 1), offsets from a 3x3 conv clamped to max(h, w) / 4.
//  - aggregation: 1x1 convs to dim / 4 channels + SELU, bilinear upsampling (corners
//    aligned) of levels 2-4 to full size, concatenated (dim channels). Score map =
//    sigmoid of a 1x1, 3x3, 3x3, 3x3 head with SELUs; feature map = the concatenation
//    L2-normalised. Both cropped back to the image. Computed without forming the
//    dim-channel map: the head's first 1x1 conv runs on each level at its own size before
//    the upsampling (both are linear), and the descriptor head evaluates the normalised
//    concatenation only at the pixels it reads.
//  - DKD: NMS (5x5 max-pool equality, two suppression rounds, as SuperPoint's), a 2-pixel
//    border zeroed, the top max_keypoints of the NMS map (threshold 0: torch.topk, so
//    always max_keypoints of them, as released, even where fewer maxima exist; threshold
//    > 0: the maxima above it, top max_keypoints), then a soft-argmax (temperature 0.1)
//    over the 5x5 patch of each integer maximum. Score = the score map sampled there.
//  - SDDH: per keypoint a 3x3 feature patch (corner at its truncated pixel - 1, clamped
//    so that the patch never touches the last row / column, as released) gives M sample
//    offsets (3x3 conv, SELU, 1x1 conv, clamped); features sampled there (bilinear, zero
//    outside), a 1x1 conv and SELU, weighted by agg_weights [M, dim, dim], summed and
//    L2-normalised.
//  - output ordered by descending NMS score; keypoints in pixels, (0, 0) the centre of
//    the top-left pixel.
//
// Parameter and buffer names are the released state dict's (block1.conv1.weight ...).
#pragma once

#include <torch/nn/module.h>
#include <torch/nn/modules/container/any.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "srpose/features/detector.h"

namespace srpose {

namespace aliked {

// Channel widths of a released variant ("aliked-t16", "aliked-n16", "aliked-n16rot",
// "aliked-n32"); throws naming an unknown one.
struct ModelConfig {
  int c1 = 0, c2 = 0, c3 = 0, c4 = 0, dim = 0;
  int patch = 3;    // K: SDDH patch size
  int samples = 0;  // M: SDDH sample positions per keypoint
};
ModelConfig ConfigOf(const std::string& model);

// torchvision.ops.deform_conv2d (stride 1, padding 1, no mask, no bias, one offset group)
// of input [B, C, H, W] with offsets [B, 18, H, W] and weight [O, C, 3, 3].
torch::Tensor DeformConv3x3(const torch::Tensor& input, const torch::Tensor& offset,
                            const torch::Tensor& weight);
// FLOPs (2 per multiply-add: convolutions, the deformable taps' products and SDDH's; not the
// bilinear sampling, norms or activations) of `model` on a width x height image, padded as
// the detector pads it, describing `keypoints` keypoints.
double ForwardFlops(const std::string& model, int width, int height, int64_t keypoints);

class SddhImpl;  // the descriptor head

}  // namespace aliked

// What a batch's forward leaves: the score map and the aggregation's inputs. The dim-channel
// feature map (levels upsampled, concatenated, L2-normalised) is never formed: the
// descriptor head reads it at the few pixels it samples (AlikedNetImpl::FeaturesAt).
struct AlikedMaps {
  torch::Tensor scores;               // [B, H, W], cropped to the images
  torch::Tensor x1;                   // [B, H', W', c1]: block1's output on the padded images
  std::vector<torch::Tensor> levels;  // [B, h, w, dim / 4]: SELU(conv_k(x_k)), k = 2, 3, 4
  int64_t top = 0, left = 0;          // the images' origin in the padded maps
};

class AlikedNetImpl : public torch::nn::Module {
 public:
  explicit AlikedNetImpl(const std::string& model);
  // images [B, 3, H, W] -> the score map and the feature map's inputs.
  AlikedMaps Maps(const torch::Tensor& images);
  // The L2-normalised feature map of element b at integer pixels (y, x) [P] of the images
  // (inside them) -> [P, dim], as the dense map's concatenation would hold it.
  torch::Tensor FeaturesAt(const AlikedMaps& maps, int64_t b, const torch::Tensor& y,
                           const torch::Tensor& x) const;
  // SDDH: descriptors [N, dim] at keypoints [N, 2] (pixels) of element b.
  torch::Tensor Describe(const AlikedMaps& maps, int64_t b, const torch::Tensor& keypoints);

 private:
  torch::Tensor ScoreHeadInput(const AlikedMaps& maps) const;

  aliked::ModelConfig config_;
  torch::nn::AnyModule block1_, block2_, block3_, block4_;
  torch::nn::Conv2d conv1_{nullptr}, conv2_{nullptr}, conv3_{nullptr}, conv4_{nullptr};
  torch::nn::Sequential score_head_{nullptr};
  std::shared_ptr<aliked::SddhImpl> desc_head_;
};
TORCH_MODULE(AlikedNet);

// The Detector over AlikedNet (detector.aliked_model); `weights` are the converted state
// dict's 76 tensors.
std::unique_ptr<Detector> MakeAlikedDetector(const DetectorOptions& options,
                                             const TensorMap& weights);

}  // namespace srpose
