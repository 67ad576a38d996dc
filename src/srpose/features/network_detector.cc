#include "srpose/features/network_detector.h"

#include <torch/torch.h>

#include <map>

#include "srpose/core/error.h"
#include "srpose/core/runtime.h"

namespace srpose {
namespace features {

torch::Tensor ToRgbTensor(const cv::Mat& image) {
  cv::Mat value;
  image.convertTo(value, CV_MAKETYPE(CV_32F, image.channels()));  // exact for 8 / 16 bit
  auto hwc =
      torch::from_blob(value.data, {value.rows, value.cols, value.channels()},
                       {static_cast<int64_t>(value.step1()), value.channels(), 1}, torch::kFloat32);
  if (image.depth() == CV_8U) hwc = hwc / 255.0f;
  if (image.depth() == CV_16U) hwc = hwc / 65535.0f;
  const auto rgb = image.channels() == 1 ? hwc.expand({-1, -1, 3})
                                         : hwc.narrow(2, 0, 3).flip({2});  // BGR(A) -> RGB
  return rgb.permute({2, 0, 1}).contiguous();
}

void UseChannelsLastKernels(torch::nn::Module& module) {
  torch::NoGradGuard no_grad;
  for (auto& p : module.parameters()) {
    if (p.dim() != 4) continue;
    const auto q = p.contiguous(torch::MemoryFormat::ChannelsLast);
    p.set_data(q.as_strided(q.sizes(), c10::get_channels_last_strides_2d(q.sizes())));
  }
}

void LoadModuleWeights(torch::nn::Module& module, const TensorMap& weights,
                       const std::string& what) {
  torch::NoGradGuard no_grad;
  auto targets = module.named_parameters(true);
  for (const auto& item : module.named_buffers(true)) targets.insert(item.key(), item.value());
  for (const auto& item : targets) {
    const auto it = weights.find(item.key());
    SRPOSE_CHECK(it != weights.end(), what, ": missing tensor '", item.key(), "'");
    SRPOSE_CHECK(it->second.sizes() == item.value().sizes(), what, ": tensor '", item.key(),
                 "' has shape ", it->second.sizes(), ", expected ", item.value().sizes());
    SRPOSE_CHECK(it->second.is_floating_point() == item.value().is_floating_point(), what,
                 ": tensor '", item.key(), "' is ",
                 it->second.is_floating_point() ? "floating point" : "not floating point");
    item.value().copy_(it->second);
  }
  for (const auto& [key, tensor] : weights) {
    SRPOSE_CHECK(targets.contains(key), what, ": unexpected tensor '", key, "'");
  }
}

}  // namespace features

namespace {

// Every channel one value: no structure to detect (as for the gray detectors).
bool IsFlatRgb(const torch::Tensor& rgb) {
  return torch::equal(rgb.amax({1, 2}), rgb.amin({1, 2}));
}

}  // namespace

RgbNetworkDetector::RgbNetworkDetector(const DetectorOptions& options, const TensorMap& weights,
                                       const std::string& convert_script)
    : options_(options),
      device_(ParseDevice(options.DeviceName())),
      precision_(ParsePrecision(options.precision, "detector.precision")) {
  CheckPrecision(precision_, device_, "detector.precision");
  SRPOSE_CHECK(!weights.empty(), options.name,
               ": no weights (set detector.weights or --checkpoint to a file from scripts/",
               convert_script, ")");
  fingerprint_ = options_.Fingerprint() + "weights: " + features::HashTensors(weights) + "\n";
}

std::vector<Features> RgbNetworkDetector::Detect(const std::vector<cv::Mat>& images) const {
  std::vector<Features> out(images.size());
  std::vector<torch::Tensor> rgb(images.size());
  std::map<std::pair<int64_t, int64_t>, std::vector<size_t>> by_size;
  for (size_t i = 0; i < images.size(); ++i) {
    features::CheckImage(images[i], "image " + std::to_string(i));
    rgb[i] = features::ToRgbTensor(features::ResizeForDetector(images[i], options_.ResizeTarget()));
    if (IsFlatRgb(rgb[i])) {
      out[i] = features::NoFeatures(descriptor_dim(), images[i].size());
    } else {
      by_size[{rgb[i].size(2), rgb[i].size(1)}].push_back(i);
    }
  }
  torch::NoGradGuard no_grad;
  for (const auto& [size, batch] : by_size) {
    std::vector<torch::Tensor> inputs;
    for (size_t i : batch) inputs.push_back(rgb[i]);
    auto found = RunBatch(torch::stack(inputs).to(device_));
    for (size_t b = 0; b < batch.size(); ++b) {
      const cv::Mat& original = images[batch[b]];
      Features& f = out[batch[b]];
      f = std::move(found[b]);
      const cv::Size used(static_cast<int>(size.first), static_cast<int>(size.second));
      f.keypoints = features::ScaleToOriginal(f.keypoints, used, original.size());
      f.width = original.cols;
      f.height = original.rows;
    }
  }
  return out;
}

}  // namespace srpose
