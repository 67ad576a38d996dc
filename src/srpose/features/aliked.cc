#include "srpose/features/aliked.h"

#include <torch/torch.h>

#include <algorithm>
#include <functional>
#include <vector>

#include "srpose/core/config.h"
#include "srpose/core/error.h"
#include "srpose/features/network_detector.h"
#include "srpose/features/superpoint.h"

namespace srpose {
namespace aliked {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

namespace {

constexpr int64_t kDivisor = 32;      // the encoder's total downsampling
constexpr int kRadius = 2;            // DKD radius (LightGlue's nms_radius)
constexpr double kTemperature = 0.1;  // DKD soft-argmax

nn::Conv2d Conv(int in, int out, int kernel, bool bias, int padding) {
  return nn::Conv2d(nn::Conv2dOptions(in, out, kernel).padding(padding).bias(bias));
}

// input [B, C, H, W] read at pixel positions y, x [B, P] (row, column; any reals):
// bilinear, each corner outside the image reading 0 (torchvision's deform_conv2d rule).
// -> [B, C, P].
torch::Tensor SampleBilinear(const torch::Tensor& input, const torch::Tensor& y,
                             const torch::Tensor& x) {
  const int64_t B = input.size(0), C = input.size(1), H = input.size(2), W = input.size(3);
  const auto flat = input.reshape({B, C, H * W});
  const auto y0 = y.floor(), x0 = x.floor();
  const auto ly = y - y0, lx = x - x0;
  torch::Tensor out;
  for (int corner = 0; corner < 4; ++corner) {
    const auto yy = y0 + corner / 2, xx = x0 + corner % 2;
    const auto wy = corner / 2 ? ly : 1 - ly, wx = corner % 2 ? lx : 1 - lx;
    const auto inside = (yy >= 0) & (yy <= H - 1) & (xx >= 0) & (xx <= W - 1);
    const auto index = (yy.clamp(0, H - 1) * W + xx.clamp(0, W - 1)).to(torch::kLong);
    const auto value = flat.gather(2, index.unsqueeze(1).expand({B, C, index.size(1)}));
    const auto term = value * (wy * wx * inside).unsqueeze(1);
    out = corner == 0 ? term : out + term;
  }
  return out;
}

}  // namespace

ModelConfig ConfigOf(const std::string& model) {
  if (model == "aliked-t16") return {8, 16, 32, 64, 64, 3, 16};
  if (model == "aliked-n16" || model == "aliked-n16rot") return {16, 32, 64, 128, 128, 3, 16};
  if (model == "aliked-n32") return {16, 32, 64, 128, 128, 3, 32};
  throw ConfigError("aliked_model", "unknown ALIKED model '" + model + "'");
}

torch::Tensor DeformConv3x3(const torch::Tensor& input, const torch::Tensor& offset,
                            const torch::Tensor& weight) {
  const int64_t B = input.size(0), C = input.size(1), H = input.size(2), W = input.size(3);
  const auto o = offset.reshape({B, 9, 2, H, W});
  const auto tap = torch::arange(9, input.options());
  const auto tap_y = (tap.div(3, "floor") - 1).view({1, 9, 1, 1});
  const auto tap_x = (tap.remainder(3) - 1).view({1, 9, 1, 1});
  const auto y = torch::arange(H, input.options()).view({1, 1, H, 1}) + tap_y + o.select(2, 0);
  const auto x = torch::arange(W, input.options()).view({1, 1, 1, W}) + tap_x + o.select(2, 1);
  // columns [B, C * 9, H * W], ordered (channel, tap) as weight.view(O, C * 9)
  const auto columns = SampleBilinear(input, y.reshape({B, -1}), x.reshape({B, -1}));
  return weight.reshape({weight.size(0), C * 9})
      .matmul(columns.view({B, C * 9, H * W}))
      .view({B, weight.size(0), H, W});
}

double ForwardFlops(const std::string& model, int width, int height, int64_t keypoints) {
  const ModelConfig c = ConfigOf(model);
  const auto padded = [](int v) {
    return static_cast<double>((v + kDivisor - 1) / kDivisor * kDivisor);
  };
  const double full = padded(width) * padded(height);
  const auto conv = [](double pixels, int in, int out, int kernel) {
    return 2.0 * pixels * in * out * kernel * kernel;
  };
  // block: two 3x3 convs (deformable: plus an 18-channel 3x3 offset conv each) and the 1x1
  const auto block = [&](double pixels, int in, int out, bool deformable, bool residual) {
    const double offsets = deformable ? conv(pixels, in, 18, 3) + conv(pixels, out, 18, 3) : 0;
    return conv(pixels, in, out, 3) + conv(pixels, out, out, 3) + offsets +
           (residual ? conv(pixels, in, out, 1) : 0);
  };
  const double p2 = full / 4, p8 = full / 64, p32 = full / 1024;
  const int q = c.dim / 4;
  double flops = block(full, 3, c.c1, false, false) + block(p2, c.c1, c.c2, false, true) +
                 block(p8, c.c2, c.c3, true, true) + block(p32, c.c3, c.c4, true, true);
  flops +=
      conv(full, c.c1, q, 1) + conv(p2, c.c2, q, 1) + conv(p8, c.c3, q, 1) + conv(p32, c.c4, q, 1);
  flops +=
      conv(full, c.dim, 8, 1) + conv(full, 8, 4, 3) + conv(full, 4, 4, 3) + conv(full, 4, 1, 3);
  // SDDH per keypoint: offsets from a K x K patch, then M samples through sf_conv and agg
  const double sddh = conv(1, c.dim, 2 * c.samples, c.patch) +
                      conv(1, 2 * c.samples, 2 * c.samples, 1) + conv(c.samples, c.dim, c.dim, 1) +
                      2.0 * c.samples * c.dim * c.dim;
  return flops + sddh * static_cast<double>(keypoints);
}

namespace {

// SELU in place: a fresh full-resolution map per activation is a pass over newly
// faulted-in memory (ALIKED is inference only: no autograd needs the inputs).
torch::Tensor SeluInPlace(torch::Tensor x) { return torch::selu_(x); }

// 3x3 conv whose taps move by offsets predicted from the input (LightGlue's
// DeformableConv2d without mask).
class DeformableConvImpl : public nn::Module {
 public:
  DeformableConvImpl(int in, int out)
      : offset_conv_(register_module("offset_conv", Conv(in, 18, 3, true, 1))),
        regular_conv_(register_module("regular_conv", Conv(in, out, 3, false, 1))) {}
  torch::Tensor forward(const torch::Tensor& x) {
    const double max_offset = std::max(x.size(2), x.size(3)) / 4.0;
    return DeformConv3x3(x, offset_conv_(x).clamp(-max_offset, max_offset), regular_conv_->weight);
  }

 private:
  nn::Conv2d offset_conv_, regular_conv_;
};
TORCH_MODULE(DeformableConv);

nn::AnyModule Conv3x3(int in, int out, bool deformable) {
  return deformable ? nn::AnyModule(DeformableConv(in, out))
                    : nn::AnyModule(Conv(in, out, 3, false, 1));
}

// conv-BN-SELU twice; with `residual` a 1x1 projection of the input is added before the
// last SELU (LightGlue's ConvBlock and ResBlock).
class BlockImpl : public nn::Module {
 public:
  BlockImpl(int in, int out, bool residual, bool deformable)
      : conv1_(Conv3x3(in, out, deformable)), conv2_(Conv3x3(out, out, deformable)) {
    register_module("conv1", conv1_.ptr());
    bn1_ = register_module("bn1", nn::BatchNorm2d(out));
    register_module("conv2", conv2_.ptr());
    bn2_ = register_module("bn2", nn::BatchNorm2d(out));
    if (residual) downsample_ = register_module("downsample", Conv(in, out, 1, true, 0));
  }
  torch::Tensor forward(const torch::Tensor& x) {
    auto y = bn2_(conv2_.forward(SeluInPlace(bn1_(conv1_.forward(x)))));
    return SeluInPlace(downsample_ ? y.add_(downsample_(x)) : y);
  }

 private:
  nn::AnyModule conv1_, conv2_;
  nn::BatchNorm2d bn1_{nullptr}, bn2_{nullptr};
  nn::Conv2d downsample_{nullptr};
};
TORCH_MODULE(Block);

torch::Tensor UpsampleTo(const torch::Tensor& x, int64_t H, int64_t W) {
  return F::interpolate(x, F::InterpolateFuncOptions()
                               .size(std::vector<int64_t>{H, W})
                               .mode(torch::kBilinear)
                               .align_corners(true));
}

}  // namespace

// The feature map read at integer pixels y, x [P] of the image -> [P, dim].
using FeatureLookup = std::function<torch::Tensor(const torch::Tensor&, const torch::Tensor&)>;

class SddhImpl : public nn::Module {
 public:
  SddhImpl(int dim, int patch, int samples) : patch_(patch), samples_(samples) {
    offset_conv_ = register_module(
        "offset_conv", nn::Sequential(Conv(dim, 2 * samples, patch, true, 0), nn::SELU(),
                                      Conv(2 * samples, 2 * samples, 1, true, 0)));
    sf_conv_ = register_module("sf_conv", Conv(dim, dim, 1, false, 0));
    agg_weights_ = register_parameter("agg_weights", torch::rand({samples, dim, dim}));
  }
  // Descriptors [N, dim] at keypoints [N, 2] (pixels) of an H x W image whose feature map
  // `at` reads at integer pixels.
  torch::Tensor forward(const FeatureLookup& at, int64_t H, int64_t W,
                        const torch::Tensor& keypoints);

 private:
  torch::Tensor Patches(const FeatureLookup& at, int64_t H, int64_t W,
                        const torch::Tensor& keypoints) const;

  int patch_, samples_;
  nn::Sequential offset_conv_{nullptr};
  nn::Conv2d sf_conv_{nullptr};
  torch::Tensor agg_weights_;
};

// [N, C, K, K] patches of the feature map whose top-left corner is the keypoint's truncated
// pixel - K / 2 + 1 (truncated again), clamped to [0, size - 1 - K].
torch::Tensor SddhImpl::Patches(const FeatureLookup& at, int64_t H, int64_t W,
                                const torch::Tensor& keypoints) const {
  const int64_t N = keypoints.size(0), K = patch_;
  const auto corner =
      (keypoints.to(torch::kLong).to(keypoints.dtype()) - patch_ / 2.0 + 1).to(torch::kLong);
  const auto step = torch::arange(patch_, corner.options());
  const auto cols =
      (corner.select(1, 0).clamp(0, W - 1 - patch_).unsqueeze(1) + step).unsqueeze(1);  // [N, 1, K]
  const auto rows =
      (corner.select(1, 1).clamp(0, H - 1 - patch_).unsqueeze(1) + step).unsqueeze(2);  // [N, K, 1]
  const auto features = at(rows.expand({N, K, K}).reshape(-1), cols.expand({N, K, K}).reshape(-1));
  return features.view({N, K, K, -1}).permute({0, 3, 1, 2});
}

namespace {

// The feature map read bilinearly at pixels (x, y) [P, 2] as grid_sample reads it (corners
// aligned, each corner outside the image reading 0) -> [P, C].
torch::Tensor SampleFeatures(const FeatureLookup& at, int64_t H, int64_t W,
                             const torch::Tensor& points) {
  const auto wh =
      torch::tensor({static_cast<float>(W - 1), static_cast<float>(H - 1)}, points.options());
  // grid_sample's own round trip: normalised to [-1, 1], back to pixels.
  const auto pixel = (2.0 * points / wh - 1 + 1) / 2 * wh;
  const auto x = pixel.select(1, 0), y = pixel.select(1, 1);
  const auto x0 = x.floor(), y0 = y.floor();
  const auto fx = x - x0, fy = y - y0;
  // [P, 4] corners (y, x order) and their weights, zero for those outside.
  const auto step = torch::tensor({0.0f, 1.0f}, points.options());
  const auto yy = (y0.unsqueeze(1) + step).unsqueeze(2).expand({-1, 2, 2}).reshape({-1, 4});
  const auto xx = (x0.unsqueeze(1) + step).unsqueeze(1).expand({-1, 2, 2}).reshape({-1, 4});
  const auto wy = torch::stack({1 - fy, fy}, 1), wx = torch::stack({1 - fx, fx}, 1);
  const auto inside = (yy >= 0) & (yy <= H - 1) & (xx >= 0) & (xx <= W - 1);
  const auto weights = (wy.unsqueeze(2) * wx.unsqueeze(1)).view({-1, 4}) * inside;
  const int64_t P = points.size(0);
  const auto values =
      at(yy.clamp(0, H - 1).to(torch::kLong).view(-1), xx.clamp(0, W - 1).to(torch::kLong).view(-1))
          .view({P, 4, -1});
  return values.mul_(weights.unsqueeze(2)).sum(1);
}

}  // namespace

torch::Tensor SddhImpl::forward(const FeatureLookup& at, int64_t H, int64_t W,
                                const torch::Tensor& keypoints) {
  const int64_t N = keypoints.size(0);
  const double max_offset = std::max(H, W) / 4.0;
  const auto offsets = offset_conv_->forward(Patches(at, H, W, keypoints))
                           .clamp(-max_offset, max_offset)
                           .view({N, 2, samples_})
                           .permute({0, 2, 1});  // [N, M, (dx, dy)]
  const auto points = (keypoints.unsqueeze(1) + offsets).reshape({-1, 2});
  const auto sampled = SampleFeatures(at, H, W, points).view({N, samples_, -1});  // [N, M, C]
  const auto features = torch::selu(sf_conv_(sampled.permute({0, 2, 1}).unsqueeze(-1)).squeeze(-1));
  const auto descriptors = torch::einsum("ncp,pcd->nd", {features, agg_weights_});
  return F::normalize(descriptors, F::NormalizeFuncOptions().p(2).dim(1));
}

}  // namespace aliked

using aliked::Block;

AlikedNetImpl::AlikedNetImpl(const std::string& model) : config_(aliked::ConfigOf(model)) {
  namespace nn = torch::nn;
  const auto& c = config_;
  block1_ = nn::AnyModule(Block(3, c.c1, /*residual=*/false, /*deformable=*/false));
  block2_ = nn::AnyModule(Block(c.c1, c.c2, true, false));
  block3_ = nn::AnyModule(Block(c.c2, c.c3, true, true));
  block4_ = nn::AnyModule(Block(c.c3, c.c4, true, true));
  register_module("block1", block1_.ptr());
  register_module("block2", block2_.ptr());
  register_module("block3", block3_.ptr());
  register_module("block4", block4_.ptr());
  const auto conv1x1 = [](int in, int out) {
    return nn::Conv2d(nn::Conv2dOptions(in, out, 1).bias(false));
  };
  conv1_ = register_module("conv1", conv1x1(c.c1, c.dim / 4));
  conv2_ = register_module("conv2", conv1x1(c.c2, c.dim / 4));
  conv3_ = register_module("conv3", conv1x1(c.c3, c.dim / 4));
  conv4_ = register_module("conv4", conv1x1(c.dim, c.dim / 4));
  const auto conv3x3 = [](int in, int out) {
    return nn::Conv2d(nn::Conv2dOptions(in, out, 3).padding(1).bias(false));
  };
  score_head_ = register_module(
      "score_head", nn::Sequential(conv1x1(c.dim, 8), nn::SELU(), conv3x3(8, 4), nn::SELU(),
                                   conv3x3(4, 4), nn::SELU(), conv3x3(4, 1)));
  desc_head_ =
      register_module("desc_head", std::make_shared<aliked::SddhImpl>(c.dim, c.patch, c.samples));
}

AlikedMaps AlikedNetImpl::Maps(const torch::Tensor& images) {
  namespace F = torch::nn::functional;
  const int64_t H = images.size(2), W = images.size(3);
  const int64_t pad_h = (aliked::kDivisor - H % aliked::kDivisor) % aliked::kDivisor;
  const int64_t pad_w = (aliked::kDivisor - W % aliked::kDivisor) % aliked::kDivisor;
  auto padded =
      F::pad(images, F::PadFuncOptions({pad_w / 2, pad_w - pad_w / 2, pad_h / 2, pad_h - pad_h / 2})
                         .mode(torch::kReplicate));
  // Channels-last throughout when the kernels are (the detector's): the full-resolution
  // maps are then never reordered, and the per-pixel products read contiguous rows.
  if (block1_.ptr()->parameters().front().is_contiguous(torch::MemoryFormat::ChannelsLast)) {
    padded = padded.contiguous(torch::MemoryFormat::ChannelsLast);
  }
  using aliked::SeluInPlace;
  const auto pool = [](const torch::Tensor& x, int64_t k) {
    return F::avg_pool2d(x, F::AvgPool2dFuncOptions(k));
  };
  const auto nhwc = [](const torch::Tensor& x) { return x.permute({0, 2, 3, 1}).contiguous(); };
  const auto x1 = block1_.forward(padded);
  const auto x2 = block2_.forward(pool(x1, 2));
  const auto x3 = block3_.forward(pool(x2, 4));
  const auto x4 = block4_.forward(pool(x3, 4));
  AlikedMaps maps;
  maps.x1 = nhwc(x1);
  maps.levels = {nhwc(SeluInPlace(conv2_(x2))), nhwc(SeluInPlace(conv3_(x3))),
                 nhwc(SeluInPlace(conv4_(x4)))};
  maps.top = pad_h / 2;
  maps.left = pad_w / 2;
  auto x = ScoreHeadInput(maps);
  for (auto layer = score_head_->begin() + 1; layer != score_head_->end(); ++layer) {
    x = layer->forward(x);
  }
  // The score head's 3x3 convs see the padding; then cropped back to the images.
  maps.scores = torch::sigmoid(x).squeeze(1).narrow(1, maps.top, H).narrow(2, maps.left, W);
  return maps;
}

namespace {

constexpr int64_t kBandRows = 8192;  // full-resolution pixels per in-cache band

// w [out, in, 1, 1] as the [in, out] right operand of a per-pixel product.
torch::Tensor PixelWeights(const torch::Tensor& w) { return w.reshape({w.size(0), -1}).t(); }

}  // namespace

// The score head's first 1x1 conv over the dim-channel concatenation, level by level: its
// slice of each level at that level's own resolution, then upsampled (bilinear upsampling is
// linear with weights summing to 1, so it commutes with the 1x1 conv). Level 1 runs in
// bands: conv1, SELU and the head's slice with the band's rows in cache. -> [B, 8, H', W'].
torch::Tensor AlikedNetImpl::ScoreHeadInput(const AlikedMaps& maps) const {
  const int64_t B = maps.x1.size(0), H = maps.x1.size(1), W = maps.x1.size(2), q = config_.dim / 4;
  const auto head = PixelWeights(score_head_->ptr<torch::nn::Conv2dImpl>(0)->weight);  // [dim, 8]
  const auto w1 = PixelWeights(conv1_->weight);
  const auto rows = maps.x1.view({B * H * W, -1});
  auto out = torch::empty({B * H * W, head.size(1)}, rows.options());
  auto hidden = torch::empty({std::min(kBandRows, B * H * W), q}, rows.options());
  for (int64_t r = 0; r < B * H * W; r += kBandRows) {
    const int64_t n = std::min(kBandRows, B * H * W - r);
    auto h = hidden.narrow(0, 0, n);
    at::mm_out(h, rows.narrow(0, r, n), w1);
    auto o = out.narrow(0, r, n);
    at::mm_out(o, torch::selu_(h), head.narrow(0, 0, q));
  }
  auto x = out.view({B, H, W, -1}).permute({0, 3, 1, 2});  // channels-last [B, 8, H, W]
  for (size_t k = 0; k < maps.levels.size(); ++k) {
    const auto& level = maps.levels[k];
    const auto low = level.view({-1, q}).mm(head.narrow(0, (k + 1) * q, q));
    x.add_(aliked::UpsampleTo(low.view({B, level.size(1), level.size(2), -1}).permute({0, 3, 1, 2}),
                              H, W));
  }
  return x;
}

torch::Tensor AlikedNetImpl::FeaturesAt(const AlikedMaps& maps, int64_t b, const torch::Tensor& y,
                                        const torch::Tensor& x) const {
  const int64_t H = maps.x1.size(1), W = maps.x1.size(2), q = config_.dim / 4;
  // Each distinct pixel once (the samples' corners repeat about twice), in memory order.
  const auto [pixels, inverse] =
      torch::_unique((y + maps.top) * W + (x + maps.left), /*sorted=*/true, /*inverse=*/true);
  const int64_t P = pixels.size(0);
  const auto py = pixels.div(W, "floor"), px = pixels.remainder(W);
  auto out = torch::empty({P, 4 * q}, maps.x1.options());
  auto level1 =
      maps.x1[b].view({H * W, -1}).index_select(0, pixels).mm(PixelWeights(conv1_->weight));
  out.narrow(1, 0, q).copy_(torch::selu_(level1));  // SELU on contiguous rows: vectorised
  // Each level upsampled as UpsampleTo does (corners aligned), read at (py, px) only: the
  // four source pixels of each in one gather, then weighted and summed.
  const auto source = [](const torch::Tensor& p, int64_t from, int64_t to) {
    const float scale = static_cast<float>(from - 1) / static_cast<float>(to - 1);
    const auto real = p.to(torch::kFloat32) * scale;
    const auto i0 = real.to(torch::kLong).clamp_max(from - 1);
    const auto i1 = (i0 + 1).clamp_max(from - 1);
    const auto f = (real - i0).clamp(0, 1);
    return std::make_pair(torch::stack({i0, i1}, 1), torch::stack({1 - f, f}, 1));  // [P, 2]
  };
  for (size_t k = 0; k < maps.levels.size(); ++k) {
    const auto& level = maps.levels[k];
    const int64_t h = level.size(1), w = level.size(2);
    const auto [rows, wy] = source(py, h, H);
    const auto [cols, wx] = source(px, w, W);
    const auto index = (rows.unsqueeze(2) * w + cols.unsqueeze(1)).view(-1);   // [P * 4]
    const auto weights = (wy.unsqueeze(2) * wx.unsqueeze(1)).view({P, 4, 1});  // (y, x) order
    const auto corners = level[b].view({h * w, -1}).index_select(0, index).view({P, 4, -1});
    auto part = out.narrow(1, (k + 1) * q, q);
    at::sum_out(part, corners.mul_(weights), 1);
  }
  // F::normalize: x / max(|x|, eps).
  out.div_(out.norm(2, 1, /*keepdim=*/true).clamp_min_(1e-12));
  return out.index_select(0, inverse);
}

torch::Tensor AlikedNetImpl::Describe(const AlikedMaps& maps, int64_t b,
                                      const torch::Tensor& keypoints) {
  const auto at = [&](const torch::Tensor& y, const torch::Tensor& x) {
    return FeaturesAt(maps, b, y, x);
  };
  return desc_head_->forward(at, maps.scores.size(1), maps.scores.size(2), keypoints);
}

namespace {

namespace F = torch::nn::functional;

// Flat indices (y W + x) of the integer maxima of each score map [B, H, W], by descending
// score: DKD's NMS and border, then torch.topk (threshold 0) or the maxima above it.
std::vector<torch::Tensor> TopMaxima(const torch::Tensor& scores, int max_keypoints,
                                     double threshold) {
  const int64_t B = scores.size(0), H = scores.size(1), W = scores.size(2);
  const int r = aliked::kRadius;
  auto nms = superpoint::SimpleNms(scores, r);
  nms.narrow(1, 0, r).zero_();
  nms.narrow(1, H - r, r).zero_();
  nms.narrow(2, 0, r).zero_();
  nms.narrow(2, W - r, r).zero_();
  const auto flat = nms.reshape({B, H * W});
  std::vector<torch::Tensor> out;
  for (int64_t b = 0; b < B; ++b) {
    if (threshold <= 0) {
      out.push_back(std::get<1>(torch::topk(flat[b], std::min<int64_t>(max_keypoints, H * W))));
      continue;
    }
    const auto candidates = torch::nonzero(flat[b] > threshold).squeeze(1);
    const int64_t k = std::min<int64_t>(max_keypoints, candidates.numel());
    out.push_back(candidates.index({std::get<1>(torch::topk(flat[b].index({candidates}), k))}));
  }
  return out;
}

// Pixel keypoints [M, 2]: each integer maximum (flat `index` into score [H, W]) moved by
// the soft-argmax of the 5x5 patch around it (zero outside the map).
torch::Tensor Refine(const torch::Tensor& score, const torch::Tensor& index) {
  const int64_t W = score.size(1), r = aliked::kRadius, side = 2 * r + 1;
  const auto padded = F::pad(score.unsqueeze(0), F::PadFuncOptions({r, r, r, r})).reshape(-1);
  const auto tap = torch::arange(side * side, index.options());
  const auto dy = tap.div(side, "floor") - r, dx = tap.remainder(side) - r;
  const auto x = index.remainder(W), y = index.div(W, "floor");
  const auto at = (y.unsqueeze(1) + r + dy) * (W + 2 * r) + (x.unsqueeze(1) + r + dx);
  const auto patch = padded.index({at});  // [M, 25]
  const auto e = ((patch - std::get<0>(patch.max(1, true))) / aliked::kTemperature).exp();
  const auto grid = torch::stack({dx, dy}, 1).to(score.dtype());
  const auto residual = e.matmul(grid) / e.sum(1, true);
  return torch::stack({x, y}, 1).to(score.dtype()) + residual;
}

class AlikedDetector : public RgbNetworkDetector {
 public:
  AlikedDetector(const DetectorOptions& options, const TensorMap& weights)
      : RgbNetworkDetector(options, weights, "convert_aliked.py"), net_(options.aliked_model) {
    features::LoadModuleWeights(*net_, weights, options.aliked_model + " weights");
    net_->eval();
    net_->to(device());
    features::UseChannelsLastKernels(*net_);
  }

 private:
  std::vector<Features> RunBatch(const torch::Tensor& images) const override {
    const int64_t H = images.size(2), W = images.size(3);
    const AlikedMaps maps = net_.ptr()->Maps(images);
    const auto& scores = maps.scores;
    const auto maxima = TopMaxima(scores, options().max_keypoints, options().threshold);
    const auto wh =
        torch::tensor({static_cast<float>(W - 1), static_cast<float>(H - 1)}, scores.options());
    std::vector<Features> out;
    for (size_t b = 0; b < maxima.size(); ++b) {
      if (maxima[b].numel() == 0) {
        out.push_back(features::NoFeatures(descriptor_dim(), cv::Size(W, H)));
        continue;
      }
      const auto normalized = Refine(scores[b], maxima[b]) / wh * 2 - 1;
      const auto sampled =
          F::grid_sample(scores[b].view({1, 1, H, W}), normalized.view({1, 1, -1, 2}),
                         F::GridSampleFuncOptions()
                             .mode(torch::kBilinear)
                             .padding_mode(torch::kZeros)
                             .align_corners(true));
      Features f;
      f.descriptors = net_.ptr()->Describe(maps, b, (normalized / 2 + 0.5) * wh).cpu();
      f.keypoints = (wh * (normalized + 1) / 2).cpu();
      f.scores = sampled.view({-1}).cpu();
      out.push_back(std::move(f));
    }
    return out;
  }

  AlikedNet net_;
};

}  // namespace

std::unique_ptr<Detector> MakeAlikedDetector(const DetectorOptions& options,
                                             const TensorMap& weights) {
  return std::make_unique<AlikedDetector>(options, weights);
}

}  // namespace srpose
