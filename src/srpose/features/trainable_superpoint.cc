#include "srpose/features/trainable_superpoint.h"

#include <torch/torch.h>

#include "srpose/core/error.h"
#include "srpose/core/runtime.h"
#include "srpose/features/network_detector.h"

namespace srpose {

bool IsTrainableSuperPointWeight(const std::string& name, const std::string& trainable) {
  if (trainable == "none" || name.rfind("convP", 0) == 0) return false;
  return name.rfind("convD", 0) == 0 || trainable == "all";
}

TrainableSuperPoint::TrainableSuperPoint(const DetectorOptions& options, const TensorMap& weights)
    : options_(options), device_(ParseDevice(options.DeviceName())) {
  options_.Check();
  SRPOSE_CHECK(options_.name == "superpoint", "detector.trainable needs SuperPoint, not ",
               options_.name);
  SRPOSE_CHECK(!weights.empty(),
               "superpoint: no weights (set detector.weights to a file from "
               "scripts/convert_superpoint.py)");
  LoadWeights(weights);
  for (auto& item : net_->named_parameters(true)) {
    item.value().set_requires_grad(IsTrainableSuperPointWeight(item.key(), options_.trainable));
  }
  net_->to(device_);
  // Nothing trains: the frozen detector's weight layout, hence its convolution kernels (on
  // AVX2 oneDNN picks other kernels for NCHW weights: other float sums).
  if (options_.trainable == "none") features::UseChannelsLastKernels(*net_);
  net_->UseGemmConvolutions(options_.GemmConvolutions());  // where autograd is off
}

void TrainableSuperPoint::LoadWeights(const TensorMap& weights) {
  superpoint::LoadWeights(*net_, weights);
}

TensorMap TrainableSuperPoint::Weights() const {
  TensorMap out;
  for (const auto& item : net_->named_parameters(true)) {
    out[item.key()] = item.value().detach().to(torch::kCPU).clone();
  }
  return out;
}

std::vector<std::pair<std::string, torch::Tensor>> TrainableSuperPoint::TrainableParameters()
    const {
  std::vector<std::pair<std::string, torch::Tensor>> out;
  for (const auto& item : net_->named_parameters(true)) {
    if (item.value().requires_grad()) out.emplace_back(item.key(), item.value());
  }
  return out;
}

Features TrainableSuperPoint::DetectOne(const torch::Tensor& image) const {
  SuperPointNetImpl& net = *net_.ptr();
  torch::Tensor features;
  {
    // The encoder keeps its activations for backward only when it trains.
    torch::AutoGradMode mode(at::GradMode::is_enabled() && options_.trainable == "all");
    features = net.Encode(image);
  }
  torch::Tensor scores;
  {
    torch::NoGradGuard no_grad;
    scores = superpoint::SimpleNms(net.Scores(features.detach()), options_.nms_radius).cpu();
  }
  torch::Tensor map;
  {
    // Frozen ("none"): no graph, so the frozen detector's kernels (the product path).
    torch::AutoGradMode mode(at::GradMode::is_enabled() && options_.trainable != "none");
    map = net.Describe(features)[0];
  }
  auto [keypoints, kept] = superpoint::SelectKeypoints(scores[0], options_);
  Features f;
  f.descriptors = superpoint::SampleDescriptors(keypoints.to(map.device()), map);
  f.keypoints = keypoints.contiguous();
  f.scores = kept.contiguous();
  f.width = static_cast<int>(image.size(3));
  f.height = static_cast<int>(image.size(2));
  return f;
}

std::vector<Features> TrainableSuperPoint::DetectTensor(const torch::Tensor& images) const {
  // One image per forward, as the frozen detector runs the training images: the same
  // results to the bit, and small buffers that the allocator reuses (first touches of
  // fresh batch-sized buffers are slow on CPU).
  std::vector<Features> out;
  for (int64_t b = 0; b < images.size(0); ++b) out.push_back(DetectOne(images.narrow(0, b, 1)));
  return out;
}

TrainableSuperPoint::Stack TrainableSuperPoint::StackImages(const std::vector<cv::Mat>& gray,
                                                            const std::vector<cv::Size>& originals,
                                                            bool pin) {
  SRPOSE_CHECK(gray.size() == originals.size(), "superpoint: ", gray.size(), " images but ",
               originals.size(), " original sizes");
  Stack stack;
  stack.originals = originals;
  std::vector<torch::Tensor> inputs;
  for (size_t i = 0; i < gray.size(); ++i) {
    SRPOSE_CHECK(
        gray[i].type() == CV_32FC1 && gray[i].isContinuous() && gray[i].size() == gray[0].size(),
        "superpoint: image ", i, " must be continuous CV_32F of the batch's size");
    if (features::IsFlat(gray[i])) continue;
    inputs.push_back(
        torch::from_blob(gray[i].data, {1, gray[i].rows, gray[i].cols}, torch::kFloat32));
    stack.live.push_back(i);
  }
  if (inputs.empty()) return stack;
  // A copy (the images may go), made straight into pinned memory when asked.
  const cv::Size frame = gray[0].size();
  stack.images = torch::empty({static_cast<int64_t>(inputs.size()), 1, frame.height, frame.width},
                              torch::TensorOptions().dtype(torch::kFloat32).pinned_memory(pin));
  at::stack_out(stack.images, inputs);
  return stack;
}

std::vector<Features> TrainableSuperPoint::Detect(const Stack& stack) const {
  std::vector<Features> out;
  for (const cv::Size& size : stack.originals) {
    out.push_back(features::NoFeatures(superpoint::kDescriptorDim, size));
  }
  if (stack.live.empty()) return out;
  const torch::Tensor images = stack.images.to(device_, /*non_blocking=*/true);
  const cv::Size frame(static_cast<int>(images.size(3)), static_cast<int>(images.size(2)));
  std::vector<Features> found = DetectTensor(images);
  for (size_t k = 0; k < stack.live.size(); ++k) {
    Features& f = found[k];
    const cv::Size& original = stack.originals[stack.live[k]];
    f.keypoints = features::ScaleToOriginal(f.keypoints, frame, original);
    f.width = original.width;
    f.height = original.height;
    out[stack.live[k]] = std::move(f);
  }
  return out;
}

}  // namespace srpose
