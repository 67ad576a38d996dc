#include "srpose/features/superpoint.h"

#include <torch/torch.h>

#include <algorithm>
#include <map>
#include <tuple>
#include <vector>

#include "srpose/core/error.h"
#include "srpose/core/precision.h"
#include "srpose/core/runtime.h"
#include "srpose/features/conv_gemm.h"
#include "srpose/features/network_detector.h"

namespace srpose {
namespace {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

constexpr int kCell = 8;
using superpoint::kDescriptorDim;

nn::Conv2d Conv(int in, int out, int kernel) {
  return nn::Conv2d(nn::Conv2dOptions(in, out, kernel).padding(kernel / 2));
}

// The (2r + 1)^2 window maximum as a row pass and a column pass: the same values (a max is
// exact in any order) for 2 (2r + 1) comparisons a pixel instead of (2r + 1)^2, which made
// the NMS a fifth of SuperPoint's time at radius 4.
torch::Tensor MaxPool(const torch::Tensor& x, int radius) {
  const int64_t k = 2 * radius + 1;
  const auto rows =
      F::max_pool2d(x.unsqueeze(1), F::MaxPool2dFuncOptions({1, k}).stride(1).padding({0, radius}));
  return F::max_pool2d(rows, F::MaxPool2dFuncOptions({k, 1}).stride(1).padding({radius, 0}))
      .squeeze(1);
}

// out = the maximum of `in` over the (2r + 1)^2 window around each pixel, clipped at the
// image's edges (max_pool2d's -inf padding), as a row pass into `rows` and a column pass:
// plain loops over whole rows that the compiler vectorises.
void WindowMax(const float* in, float* rows, float* out, int64_t H, int64_t W, int r) {
  for (int64_t y = 0; y < H; ++y) {
    const float* a = in + y * W;
    float* t = rows + y * W;
    std::copy(a, a + W, t);
    for (int64_t d = 1; d <= r && d < W; ++d) {
      for (int64_t x = 0; x + d < W; ++x) t[x] = a[x + d] > t[x] ? a[x + d] : t[x];
      for (int64_t x = d; x < W; ++x) t[x] = a[x - d] > t[x] ? a[x - d] : t[x];
    }
  }
  for (int64_t y = 0; y < H; ++y) {
    float* o = out + y * W;
    std::copy(rows + y * W, rows + (y + 1) * W, o);
    for (int64_t d = 1; d <= r; ++d) {
      for (const int64_t yy : {y - d, y + d}) {
        if (yy < 0 || yy >= H) continue;
        const float* t = rows + yy * W;
        for (int64_t x = 0; x < W; ++x) o[x] = t[x] > o[x] ? t[x] : o[x];
      }
    }
  }
}

// SimpleNms on one float map: SimpleNmsOps' steps on buffers of the image's size (its
// pooling and masks were ~30 ms of a 640 x 480 detection; these loops take a few).
void NmsImage(const float* s, float* out, int64_t H, int64_t W, int r) {
  const auto n = static_cast<size_t>(H * W);
  std::vector<float> keep(n), pooled(n), rows(n), suppressed(n), rest(n);
  WindowMax(s, rows.data(), pooled.data(), H, W, r);
  for (size_t i = 0; i < n; ++i) keep[i] = s[i] == pooled[i] ? 1.0f : 0.0f;
  for (int round = 0; round < 2; ++round) {
    WindowMax(keep.data(), rows.data(), suppressed.data(), H, W, r);
    for (size_t i = 0; i < n; ++i) rest[i] = suppressed[i] > 0 ? 0.0f : s[i];
    WindowMax(rest.data(), rows.data(), pooled.data(), H, W, r);
    for (size_t i = 0; i < n; ++i) {
      if (rest[i] == pooled[i] && suppressed[i] == 0) keep[i] = 1.0f;
    }
  }
  for (size_t i = 0; i < n; ++i) out[i] = keep[i] > 0 ? s[i] : 0.0f;
}

}  // namespace

SuperPointNetImpl::SuperPointNetImpl() {
  conv1a = register_module("conv1a", Conv(1, 64, 3));
  conv1b = register_module("conv1b", Conv(64, 64, 3));
  conv2a = register_module("conv2a", Conv(64, 64, 3));
  conv2b = register_module("conv2b", Conv(64, 64, 3));
  conv3a = register_module("conv3a", Conv(64, 128, 3));
  conv3b = register_module("conv3b", Conv(128, 128, 3));
  conv4a = register_module("conv4a", Conv(128, 128, 3));
  conv4b = register_module("conv4b", Conv(128, 128, 3));
  convPa = register_module("convPa", Conv(128, 256, 3));
  convPb = register_module("convPb", Conv(256, 65, 1));
  convDa = register_module("convDa", Conv(128, 256, 3));
  convDb = register_module("convDb", Conv(256, kDescriptorDim, 1));
}

std::pair<torch::Tensor, torch::Tensor> SuperPointNetImpl::forward(const torch::Tensor& image) {
  const auto features = Encode(image);
  return {Scores(features), Describe(features)};
}

bool SuperPointNetImpl::GemmApplies(const torch::Tensor& x) const {
  return gemm_ && x.is_cpu() && x.scalar_type() == torch::kFloat32 && !at::GradMode::is_enabled() &&
         !AutocastState::Current().cpu;
}

namespace {

// max(0, c(in)) (2x2 max-pooled when `pool`) as a new map with a border of `pad` pixels.
features::NhwcMap ConvRelu(const nn::Conv2d& c, const features::NhwcMap& in, bool pool, int64_t pad,
                           WorkerPool* workers) {
  const auto out = features::NewMap(in.B, pool ? in.H / 2 : in.H, pool ? in.W / 2 : in.W,
                                    c->options.out_channels(), pad);
  features::Conv3x3Relu(in, features::PackConv3x3(c->weight, c->bias), pool, out, workers);
  return out;
}

}  // namespace

torch::Tensor SuperPointNetImpl::EncodeGemm(const torch::Tensor& image) {
  const auto workers = pool_.Get(std::max(1, Threads()));
  // Each map is written with the zero border the next convolution reads.
  const auto conv = [&](const nn::Conv2d& c, const features::NhwcMap& in, bool pool, int64_t pad) {
    return ConvRelu(c, in, pool, pad, workers.get());
  };
  auto x = conv(conv1a, features::BorderedMap(image), false, 1);
  x = conv(conv1b, x, true, 1);
  x = conv(conv2b, conv(conv2a, x, false, 1), true, 1);
  x = conv(conv3b, conv(conv3a, x, false, 1), true, 1);
  return features::AsNchw(conv(conv4b, conv(conv4a, x, false, 1), false, 0));
}

torch::Tensor SuperPointNetImpl::HeadConvRelu(nn::Conv2d& conv, const torch::Tensor& features) {
  if (!GemmApplies(features)) return conv(features).relu_();
  return features::AsNchw(ConvRelu(conv, features::BorderedMap(features), false, 0,
                                   pool_.Get(std::max(1, Threads())).get()));
}

torch::Tensor SuperPointNetImpl::Encode(const torch::Tensor& image) {
  if (GemmApplies(image)) return EncodeGemm(image);
  // Channels-last from the first 64-channel map on: oneDNN's convolutions run about 1.6x
  // faster on that layout than on NCHW here (docs/PERFORMANCE.md); the layout follows
  // through every later convolution, ReLU and pooling. The ReLUs are in place: a fresh
  // output map is a pass over newly faulted-in memory, ~1.3x the encoder's time here.
  const auto pool = [](const torch::Tensor& x) {
    return F::max_pool2d(x, F::MaxPool2dFuncOptions(2));
  };
  auto x = conv1a(image).relu_().contiguous(torch::MemoryFormat::ChannelsLast);
  x = conv1b(x).relu_();
  x = conv2b(conv2a(pool(x)).relu_()).relu_();
  x = conv3b(conv3a(pool(x)).relu_()).relu_();
  return conv4b(conv4a(pool(x)).relu_()).relu_();
}

torch::Tensor SuperPointNetImpl::Scores(const torch::Tensor& features) {
  const int64_t B = features.size(0), h = features.size(2), w = features.size(3);
  // Channel a * 8 + b of cell (i, j) is pixel (8 i + a, 8 j + b).
  // The softmax (and all that follows) in float32 under bf16 autocast.
  auto scores = torch::softmax(AtLeastFloat32(convPb(HeadConvRelu(convPa, features))), 1)
                    .narrow(1, 0, kCell * kCell);
  return scores.permute({0, 2, 3, 1})
      .reshape({B, h, w, kCell, kCell})
      .permute({0, 1, 3, 2, 4})
      .reshape({B, h * kCell, w * kCell});
}

torch::Tensor SuperPointNetImpl::Describe(const torch::Tensor& features) {
  const auto descriptors = AtLeastFloat32(convDb(HeadConvRelu(convDa, features)));
  return F::normalize(descriptors, F::NormalizeFuncOptions().p(2).dim(1));
}

namespace superpoint {

void LoadWeights(torch::nn::Module& net, const TensorMap& weights) {
  features::LoadModuleWeights(net, weights, "superpoint weights");
}

torch::Tensor SimpleNms(const torch::Tensor& scores, int radius) {
  if (radius <= 0) return scores;
  if (!scores.is_cpu() || scores.scalar_type() != torch::kFloat32) {
    return SimpleNmsOps(scores, radius);
  }
  const auto in = scores.contiguous();
  auto out = torch::empty_like(in);
  const int64_t B = in.size(0), H = in.size(1), W = in.size(2);
  const float* src = in.data_ptr<float>();
  float* dst = out.data_ptr<float>();
  for (int64_t b = 0; b < B; ++b) NmsImage(src + b * H * W, dst + b * H * W, H, W, radius);
  return out;
}

torch::Tensor SimpleNmsOps(const torch::Tensor& scores, int radius) {
  if (radius <= 0) return scores;
  const auto zeros = torch::zeros_like(scores);
  auto keep = scores == MaxPool(scores, radius);
  for (int round = 0; round < 2; ++round) {
    const auto suppressed = MaxPool(keep.to(scores.dtype()), radius) > 0;
    const auto rest = torch::where(suppressed, zeros, scores);
    keep = keep | ((rest == MaxPool(rest, radius)) & ~suppressed);
  }
  return torch::where(keep, scores, zeros);
}

std::pair<torch::Tensor, torch::Tensor> SelectKeypoints(const torch::Tensor& scores,
                                                        const DetectorOptions& options) {
  auto s = scores.clone();
  const int64_t H = s.size(0), W = s.size(1);
  const int64_t b = options.border;
  if (b > 0) {
    s.narrow(0, 0, std::min(b, H)).fill_(-1);
    s.narrow(0, std::max<int64_t>(0, H - b), std::min(b, H)).fill_(-1);
    s.narrow(1, 0, std::min(b, W)).fill_(-1);
    s.narrow(1, std::max<int64_t>(0, W - b), std::min(b, W)).fill_(-1);
  }
  const auto rows_cols = torch::nonzero(s > options.threshold);  // [n, 2] row-major order
  if (rows_cols.size(0) == 0) return {torch::zeros({0, 2}), torch::zeros({0})};
  const auto candidates = s.index({rows_cols.select(1, 0), rows_cols.select(1, 1)});
  const int64_t k = std::min<int64_t>(options.max_keypoints, candidates.size(0));
  const auto [top, index] = torch::topk(candidates, k, 0, true, true);
  const auto yx = rows_cols.index_select(0, index);
  return {yx.flip({1}).to(torch::kFloat32), top};
}

torch::Tensor SampleDescriptors(const torch::Tensor& keypoints, const torch::Tensor& map) {
  const int64_t C = map.size(0), h = map.size(1), w = map.size(2);
  if (keypoints.size(0) == 0) return torch::zeros({0, C}, map.options());
  const double half = kCell / 2.0;
  const auto extent =
      torch::tensor({w * kCell - half - 0.5, h * kCell - half - 0.5}, keypoints.options());
  const auto grid = ((keypoints - half + 0.5) / extent * 2 - 1).view({1, 1, -1, 2});
  auto d = F::grid_sample(map.unsqueeze(0), grid.to(map.dtype()),
                          F::GridSampleFuncOptions()
                              .mode(torch::kBilinear)
                              .padding_mode(torch::kZeros)
                              .align_corners(true));
  d = F::normalize(d.view({C, -1}), F::NormalizeFuncOptions().p(2).dim(0));
  return d.t().contiguous();
}

double ForwardFlops(int width, int height) {
  // (in, out, kernel, level): level l runs on (w / 2^l) x (h / 2^l) pixels
  const int convs[][4] = {{1, 64, 3, 0},    {64, 64, 3, 0},   {64, 64, 3, 1},   {64, 64, 3, 1},
                          {64, 128, 3, 2},  {128, 128, 3, 2}, {128, 128, 3, 3}, {128, 128, 3, 3},
                          {128, 256, 3, 3}, {256, 65, 1, 3},  {128, 256, 3, 3}, {256, 256, 1, 3}};
  double flops = 0;
  for (const auto& [in, out, k, level] : convs) {
    flops += 2.0 * in * out * k * k * (width >> level) * (height >> level);
  }
  return flops;
}

}  // namespace superpoint

namespace {

class SuperPointDetector : public Detector {
 public:
  SuperPointDetector(const DetectorOptions& options, const TensorMap& weights)
      : options_(options),
        device_(ParseDevice(options.DeviceName())),
        precision_(ParsePrecision(options.precision, "detector.precision")) {
    CheckPrecision(precision_, device_, "detector.precision");
    SRPOSE_CHECK(!weights.empty(),
                 "superpoint: no weights (the checkpoint has no extractor tensors; set "
                 "detector.weights to a file from scripts/convert_superpoint.py)");
    superpoint::LoadWeights(*net_, weights);
    net_->eval();
    net_->to(device_);
    features::UseChannelsLastKernels(*net_);  // channels-last maps from conv1a on
    net_->UseGemmConvolutions(options_.GemmConvolutions());
    fingerprint_ = options_.Fingerprint() + "weights: " + features::HashTensors(weights) + "\n";
  }

  std::vector<Features> Detect(const std::vector<cv::Mat>& images) const override {
    std::vector<Features> out(images.size());
    std::map<std::pair<int, int>, std::vector<size_t>> by_size;
    std::vector<cv::Mat> gray(images.size());
    for (size_t i = 0; i < images.size(); ++i) {
      features::CheckImage(images[i], "image " + std::to_string(i));
      gray[i] =
          features::ToGrayFloat(features::ResizeForDetector(images[i], options_.ResizeTarget()));
      if (features::IsFlat(gray[i])) {
        out[i] = features::NoFeatures(kDescriptorDim, images[i].size());
      } else {
        by_size[{gray[i].cols, gray[i].rows}].push_back(i);
      }
    }
    for (const auto& [size, batch] : by_size) RunBatch(images, gray, batch, &out);
    return out;
  }

  int descriptor_dim() const override { return kDescriptorDim; }
  std::string name() const override { return "superpoint"; }
  std::string fingerprint() const override { return DeviceFingerprint(fingerprint_, device_); }

 private:
  void RunBatch(const std::vector<cv::Mat>& images, const std::vector<cv::Mat>& gray,
                const std::vector<size_t>& batch, std::vector<Features>* out) const {
    torch::NoGradGuard no_grad;
    std::vector<torch::Tensor> inputs;
    for (size_t i : batch) {
      inputs.push_back(
          torch::from_blob(gray[i].data, {1, gray[i].rows, gray[i].cols}, torch::kFloat32));
    }
    torch::Tensor scores, maps;
    {
      const ScopedAutocast autocast(AutocastState::For(precision_, device_.type()));
      std::tie(scores, maps) = net_.ptr()->forward(torch::stack(inputs).to(device_));
    }
    const auto nms = superpoint::SimpleNms(scores, options_.nms_radius).cpu();
    const auto maps_cpu = maps.cpu();
    for (size_t b = 0; b < batch.size(); ++b) {
      const cv::Mat& original = images[batch[b]];
      auto [keypoints, kept] = superpoint::SelectKeypoints(nms[b], options_);
      Features& f = (*out)[batch[b]];
      f.descriptors = superpoint::SampleDescriptors(keypoints, maps_cpu[b]);
      f.keypoints = features::ScaleToOriginal(keypoints, gray[batch[b]].size(), original.size());
      f.scores = kept.contiguous();
      f.width = original.cols;
      f.height = original.rows;
    }
  }

  DetectorOptions options_;
  torch::Device device_;
  Precision precision_;
  SuperPointNet net_;
  std::string fingerprint_;
};

}  // namespace

std::unique_ptr<Detector> MakeSuperPointDetector(const DetectorOptions& options,
                                                 const TensorMap& weights) {
  return std::make_unique<SuperPointDetector>(options, weights);
}

}  // namespace srpose
