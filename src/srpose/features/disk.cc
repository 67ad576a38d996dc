#include "srpose/features/disk.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>

#include "srpose/core/precision.h"
#include "srpose/features/network_detector.h"

namespace srpose {
namespace {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

constexpr int kKernel = 5;
constexpr int kWindow = 5;        // NMS window (LightGlue's nms_window_size)
constexpr int64_t kDivisor = 16;  // 2^(number of up blocks)
const std::vector<int> kDown = {16, 32, 64, 64, 64};
const std::vector<int> kUp = {64, 64, 64, disk::kDescriptorDim + 1};

torch::Tensor Upsample2(const torch::Tensor& x) {
  return F::interpolate(x, F::InterpolateFuncOptions()
                               .scale_factor(std::vector<double>{2.0, 2.0})
                               .mode(torch::kBilinear)
                               .align_corners(false));
}

// A parameter-free module whose child `name` is `conv` (kornia's block wrappers).
std::shared_ptr<nn::Module> Wrap(const std::string& name, const DiskConv& conv) {
  auto block = std::make_shared<nn::Module>();
  block->register_module(name, conv.ptr());
  return block;
}

}  // namespace

DiskConvImpl::DiskConvImpl(int in, int out, bool plain) {
  if (!plain) prelu_ = register_module("1", nn::PReLU(nn::PReLUOptions().num_parameters(in)));
  conv_ =
      register_module("3", nn::Conv2d(nn::Conv2dOptions(in, out, kKernel).padding(kKernel / 2)));
}

torch::Tensor DiskConvImpl::forward(const torch::Tensor& x) {
  if (!prelu_) return conv_(x);
  return conv_(prelu_(F::instance_norm(x, F::InstanceNormFuncOptions().eps(1e-5))));
}

DiskNetImpl::DiskNetImpl() {
  auto unet = register_module("unet", std::make_shared<nn::Module>());
  auto path_down = unet->register_module("path_down", nn::ModuleList());
  auto path_up = unet->register_module("path_up", nn::ModuleList());
  int in = 3;
  for (size_t i = 0; i < kDown.size(); ++i) {
    down_.emplace_back(in, kDown[i], /*plain=*/i == 0);
    path_down->push_back(Wrap("1", down_.back()));
    in = kDown[i];
  }
  for (size_t i = 0; i < kUp.size(); ++i) {
    const int skip = kDown[kDown.size() - 2 - i];  // the down level of the same resolution
    up_.emplace_back(in + skip, kUp[i], /*plain=*/false);
    path_up->push_back(Wrap("conv", up_.back()));
    in = kUp[i];
  }
}

torch::Tensor DiskNetImpl::forward(const torch::Tensor& images) {
  // levels = [input, full resolution, 1/2, 1/4, 1/8, 1/16]
  std::vector<torch::Tensor> levels = {images};
  for (size_t i = 0; i < down_.size(); ++i) {
    const auto& x = levels.back();
    levels.push_back(down_[i](i == 0 ? x : F::avg_pool2d(x, F::AvgPool2dFuncOptions(2))));
  }
  auto x = levels.back();
  for (size_t i = 0; i < up_.size(); ++i) {
    x = up_[i](torch::cat({Upsample2(x), levels[levels.size() - 2 - i]}, 1));
  }
  return x;
}

namespace disk {

std::vector<std::pair<torch::Tensor, torch::Tensor>> SelectKeypoints(const torch::Tensor& logits,
                                                                     int max_keypoints,
                                                                     double threshold) {
  const int64_t H = logits.size(1), W = logits.size(2);
  const auto index =
      std::get<1>(torch::max_pool2d_with_indices(logits.unsqueeze(1), kWindow, 1, kWindow / 2));
  const auto own = torch::arange(H * W, index.options()).view({1, H, W});
  const auto keep = (index.squeeze(1) == own) & (logits > threshold);
  std::vector<std::pair<torch::Tensor, torch::Tensor>> out;
  for (int64_t b = 0; b < logits.size(0); ++b) {
    const auto yx = torch::nonzero(keep[b]);  // raster order
    auto logp = logits[b].masked_select(keep[b]);
    if (logp.numel() == 0) {
      out.emplace_back(torch::zeros({0, 2}), torch::zeros({0}));
      continue;
    }
    const int64_t k = std::min<int64_t>(max_keypoints + 1, logp.numel());
    const auto minus_threshold = std::get<0>(torch::kthvalue(-logp, k));
    const auto above = logp > -minus_threshold;
    auto xy = yx.index({above}).flip({1});
    logp = logp.index({above});
    const int64_t n = std::min<int64_t>(max_keypoints, logp.numel());
    out.emplace_back(xy.narrow(0, 0, n).to(torch::kFloat32), logp.narrow(0, 0, n));
  }
  return out;
}

double ForwardFlops(int width, int height) {
  const auto padded = [](int v) {
    return static_cast<double>((v + kDivisor - 1) / kDivisor * kDivisor);
  };
  const double pixels = padded(width) * padded(height), taps = kKernel * kKernel;
  double flops = 0;
  int in = 3;
  for (size_t i = 0; i < kDown.size(); ++i) {  // level i has pixels / 4^i
    flops += 2 * taps * in * kDown[i] * pixels / std::pow(4.0, i);
    in = kDown[i];
  }
  for (size_t i = 0; i < kUp.size(); ++i) {
    const int cat = in + kDown[kDown.size() - 2 - i];
    flops += 2 * taps * cat * kUp[i] * pixels / std::pow(4.0, kUp.size() - 1 - i);
    in = kUp[i];
  }
  return flops;
}

}  // namespace disk

namespace {

class DiskDetector : public RgbNetworkDetector {
 public:
  DiskDetector(const DetectorOptions& options, const TensorMap& weights)
      : RgbNetworkDetector(options, weights, "convert_disk.py") {
    features::LoadModuleWeights(*net_, weights, "disk weights");
    net_->eval();
    net_->to(device());
  }

 private:
  std::vector<Features> RunBatch(const torch::Tensor& images) const override {
    const int64_t H = images.size(2), W = images.size(3);
    const auto padded =
        F::pad(images, F::PadFuncOptions({0, (kDivisor - W % kDivisor) % kDivisor, 0,
                                          (kDivisor - H % kDivisor) % kDivisor}));
    torch::Tensor dense_out;
    {
      const ScopedAutocast autocast(Autocast());
      dense_out = net_.ptr()->forward(padded);
    }
    const auto out = AtLeastFloat32(dense_out).narrow(2, 0, H).narrow(3, 0, W);
    const auto dense = out.narrow(1, 0, disk::kDescriptorDim);
    const auto found = disk::SelectKeypoints(out.select(1, disk::kDescriptorDim),
                                             options().max_keypoints, options().threshold);
    std::vector<Features> result(found.size());
    for (size_t b = 0; b < found.size(); ++b) {
      const auto& [xy, logp] = found[b];
      const auto x = xy.select(1, 0).to(torch::kLong), y = xy.select(1, 1).to(torch::kLong);
      const auto d = dense[b].index({torch::indexing::Slice(), y, x}).t();
      result[b].keypoints = xy.cpu();
      result[b].scores = logp.contiguous().cpu();
      result[b].descriptors =
          F::normalize(d, F::NormalizeFuncOptions().p(2).dim(1).eps(1e-12)).contiguous().cpu();
    }
    return result;
  }

  DiskNet net_;
};

}  // namespace

std::unique_ptr<Detector> MakeDiskDetector(const DetectorOptions& options,
                                           const TensorMap& weights) {
  return std::make_unique<DiskDetector>(options, weights);
}

}  // namespace srpose
