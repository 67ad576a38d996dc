// SuperPoint (DeTone et al. 2018) as SRPose runs it (docs/MODEL.md "SuperPoint"): a VGG encoder
// of 3x3 convs with three 2x max-pools, a 65-way score head (64 cell pixels + dustbin)
// and a 256-d descriptor head at 1/8 resolution; NMS by max-pooling, border removal, a
// score threshold, top-k, and bilinear descriptor sampling at the keypoints.
//
// Parameter names are the released `extractor.` keys without the prefix (conv1a ... convDb),
// so LoadStateDict takes a checkpoint's extractor_state as it is.
#pragma once

#include <torch/nn/module.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/pimpl.h>

#include <utility>

#include "srpose/core/worker_pool.h"
#include "srpose/features/detector.h"

namespace srpose {

class SuperPointNetImpl : public torch::nn::Module {
 public:
  SuperPointNetImpl();
  // image [B, 1, H, W] in [0, 1] -> dense scores [B, 8 (H / 8), 8 (W / 8)] (softmax
  // probabilities, dustbin dropped) and L2-normalised descriptors [B, 256, H / 8, W / 8].
  std::pair<torch::Tensor, torch::Tensor> forward(const torch::Tensor& image);
  // The three stages of forward: the VGG encoder (image -> [B, 128, H / 8, W / 8]), the
  // score head (-> dense scores) and the descriptor head (-> normalised descriptor map).
  torch::Tensor Encode(const torch::Tensor& image);
  torch::Tensor Scores(const torch::Tensor& features);
  torch::Tensor Describe(const torch::Tensor& features);
  // With `on`, float32 CPU inference without autograd runs the 3x3 convolutions as sgemm
  // products (features/conv_gemm.h, detector.cpu_conv); autograd, autocast and CUDA stay
  // on LibTorch's convolutions.
  void UseGemmConvolutions(bool on) { gemm_ = on; }

 private:
  bool GemmApplies(const torch::Tensor& x) const;
  torch::Tensor EncodeGemm(const torch::Tensor& image);
  // max(0, conv(features) + bias) of a 3x3 head convolution.
  torch::Tensor HeadConvRelu(torch::nn::Conv2d& conv, const torch::Tensor& features);

  bool gemm_ = false;
  LazyWorkerPool pool_;  // the product path's band workers
  torch::nn::Conv2d conv1a{nullptr}, conv1b{nullptr}, conv2a{nullptr}, conv2b{nullptr},
      conv3a{nullptr}, conv3b{nullptr}, conv4a{nullptr}, conv4b{nullptr}, convPa{nullptr},
      convPb{nullptr}, convDa{nullptr}, convDb{nullptr};
};
TORCH_MODULE(SuperPointNet);

namespace superpoint {

constexpr int kDescriptorDim = 256;

// Copies the 24 named tensors into `net`, refusing missing, unexpected or mis-shaped ones.
void LoadWeights(torch::nn::Module& net, const TensorMap& weights);

// keep = s == maxpool(s), then two rounds of suppression around kept maxima (docs/MODEL.md);
// scores [B, H, W] -> same shape with non-maxima set to 0. Float32 maps on the CPU go
// through plain loops, any other through SimpleNmsOps; both give the same values.
torch::Tensor SimpleNms(const torch::Tensor& scores, int radius);
// The same with tensor operations (max pooling and masks), on any device and dtype.
torch::Tensor SimpleNmsOps(const torch::Tensor& scores, int radius);
// Keypoints [N, 2] (x, y) of one score map [H, W]: NMS'ed scores > threshold, outside
// the border, top `max_keypoints` by score (descending). Returns {keypoints, scores}.
std::pair<torch::Tensor, torch::Tensor> SelectKeypoints(const torch::Tensor& scores,
                                                        const DetectorOptions& options);
// Bilinear descriptors [N, 256] at keypoints [N, 2] from one map [256, h, w] (cell 8).
torch::Tensor SampleDescriptors(const torch::Tensor& keypoints, const torch::Tensor& map);
// FLOPs (2 per multiply-add, convolutions only) of the network on a width x height image.
double ForwardFlops(int width, int height);

}  // namespace superpoint

// The Detector over SuperPointNet. `weights`: the 24 tensors conv1a.weight ... convDb.bias.
std::unique_ptr<Detector> MakeSuperPointDetector(const DetectorOptions& options,
                                                 const TensorMap& weights);

}  // namespace srpose
