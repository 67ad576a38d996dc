#include "srpose/features/registry.h"

#include <torch/torch.h>

#include <cmath>
#include <tuple>

#include "srpose/core/error.h"
#include "srpose/core/registry.h"
#include "srpose/features/aliked.h"
#include "srpose/features/disk.h"
#include "srpose/features/opencv_detectors.h"
#include "srpose/features/superpoint.h"

namespace srpose {
namespace {

// A freshly initialised (seeded) network's parameters and buffers by name.
TensorMap SeededState(const std::function<std::shared_ptr<torch::nn::Module>()>& make) {
  torch::manual_seed(0);
  const auto net = make();
  TensorMap w;
  for (const auto& item : net->named_parameters()) w[item.key()] = item.value().detach();
  for (const auto& item : net->named_buffers()) w[item.key()] = item.value();
  return w;
}

// SuperPoint's released shapes (docs/MODEL.md): He-scaled normal weights, zero biases (what
// `srpose bench` has always timed without --checkpoint).
TensorMap RandomSuperPointWeights(const DetectorOptions&) {
  const std::vector<std::tuple<const char*, int64_t, int64_t, int64_t>> convs = {
      {"conv1a", 1, 64, 3},    {"conv1b", 64, 64, 3},   {"conv2a", 64, 64, 3},
      {"conv2b", 64, 64, 3},   {"conv3a", 64, 128, 3},  {"conv3b", 128, 128, 3},
      {"conv4a", 128, 128, 3}, {"conv4b", 128, 128, 3}, {"convPa", 128, 256, 3},
      {"convPb", 256, 65, 1},  {"convDa", 128, 256, 3}, {"convDb", 256, 256, 1}};
  torch::manual_seed(0);
  TensorMap w;
  for (const auto& [name, in, out, k] : convs) {
    w[std::string(name) + ".weight"] =
        torch::randn({out, in, k, k}) / std::sqrt(double(in * k * k));
    w[std::string(name) + ".bias"] = torch::zeros({out});
  }
  return w;
}

std::vector<DetectorSpec> BuiltIn() {
  std::vector<DetectorSpec> specs;
  specs.push_back(
      {"superpoint", "SuperPoint (the paper's detector; bf16 on the CPU with AVX512_BF16)",
       [](const DetectorOptions&) { return superpoint::kDescriptorDim; }, true, true,
       MakeSuperPointDetector,
       [](const DetectorOptions&, int w, int h, int64_t) { return superpoint::ForwardFlops(w, h); },
       RandomSuperPointWeights, nullptr});
  specs.back().gemm_convolutions = true;
  specs.push_back({"sift", "OpenCV SIFT, RootSIFT with detector.root_sift",
                   [](const DetectorOptions&) { return 128; }, false, false,
                   [](const DetectorOptions& o, const TensorMap&) { return MakeSiftDetector(o); },
                   nullptr, nullptr, nullptr});
  // ORB's 256 bits unpacked to +-1/16, so that the cosine of two ORB descriptors is
  // 1 - 2 hamming / 256.
  specs.push_back({"orb", "OpenCV ORB", [](const DetectorOptions&) { return 256; }, false, false,
                   [](const DetectorOptions& o, const TensorMap&) { return MakeOrbDetector(o); },
                   nullptr, nullptr, nullptr});
  specs.push_back(
      {"disk", "DISK (kornia's depth weights)",
       [](const DetectorOptions&) { return disk::kDescriptorDim; }, true, true, MakeDiskDetector,
       [](const DetectorOptions&, int w, int h, int64_t) { return disk::ForwardFlops(w, h); },
       [](const DetectorOptions&) { return SeededState([] { return DiskNet().ptr(); }); },
       nullptr});
  // In bf16 ALIKED's small encoder moved 30% of the keypoints of its fixture by more than a
  // pixel (DISK 3.5%, SuperPoint 3.3%): fp32 only.
  specs.push_back({"aliked", "ALIKED (detector.aliked_model picks the released variant)",
                   [](const DetectorOptions& o) { return aliked::ConfigOf(o.aliked_model).dim; },
                   true, false, MakeAlikedDetector,
                   [](const DetectorOptions& o, int w, int h, int64_t keypoints) {
                     return aliked::ForwardFlops(o.aliked_model, w, h, keypoints);
                   },
                   [](const DetectorOptions& o) {
                     return SeededState([&] { return AlikedNet(o.aliked_model).ptr(); });
                   },
                   [](const DetectorOptions& o) { return o.aliked_model; }});
  return specs;
}

Registry<DetectorSpec>& MutableTable() {
  static Registry<DetectorSpec> table("detector", BuiltIn());
  return table;
}

}  // namespace

const std::vector<DetectorSpec>& Detectors() { return MutableTable().All(); }
const DetectorSpec* FindDetector(const std::string& name) { return MutableTable().Find(name); }
const DetectorSpec& DetectorNamed(const std::string& name) { return MutableTable().Named(name); }
std::vector<std::string> DetectorNames() { return MutableTable().Names(); }
std::string DetectorNameList() { return NameList(DetectorNames()); }

bool RegisterDetector(DetectorSpec spec) {
  SRPOSE_CHECK(spec.descriptor_dim && spec.make, "registering detector '", spec.name,
               "': the entry needs descriptor_dim and make");
  MutableTable().Add(std::move(spec));
  return true;
}

}  // namespace srpose
