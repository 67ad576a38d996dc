#include "srpose/features/options.h"

#include "srpose/core/config.h"
#include "srpose/core/cpu_profile.h"
#include "srpose/core/registry.h"
#include "srpose/features/conv_gemm.h"
#include "srpose/features/registry.h"

namespace srpose {

bool HasBf16(const std::string& name) {
  const DetectorSpec* spec = FindDetector(name);
  return spec && spec->bf16;
}

namespace {

// "superpoint and disk": the registered detectors with bf16 kernels.
std::string Bf16Detectors() {
  std::vector<std::string> names;
  for (const auto& spec : Detectors()) {
    if (spec.bf16) names.push_back(spec.name);
  }
  return NameList(names, " and ");
}

}  // namespace

std::vector<std::string> DetectorChoices() { return DetectorNames(); }

std::pair<int, int> DetectorOptions::ResizeTarget() const {
  if (resize == "none") return {0, 0};
  int w = 0, h = 0;
  if (!ParseWxH(resize, &w, &h) || w < 8 || h < 8 || w > 16384 || h > 16384) {
    throw ConfigError("resize",
                      "must be WxH with 8 <= W, H <= 16384, or none (got '" + resize + "')");
  }
  return {w, h};
}

int DetectorOptions::DescriptorDim() const { return DetectorNamed(name).descriptor_dim(*this); }

bool DetectorOptions::HasWeights() const { return DetectorNamed(name).needs_weights; }

bool DetectorOptions::GemmConvolutions() const {
  if (!DetectorNamed(name).gemm_convolutions || DeviceName() != "cpu" ||
      !features::HasGemmConvolutions()) {
    return false;
  }
  return cpu_conv == "gemm" || (cpu_conv == "auto" && !CpuProfileAllowsAvx512());
}

std::string DetectorOptions::CpuConvKernels() const {
  return GemmConvolutions() ? "gemm" : "libtorch";
}

std::string DetectorOptions::Fingerprint() const {
  DetectorOptions copy = *this;
  // The kernels that ran, not the request: they round differently.
  copy.cpu_conv = CpuConvKernels();
  copy.device.clear();
  copy.weights.clear();
  copy.trainable.clear();
  return WriteConfig(copy);
}

void DetectorOptions::Check() const {
  DetectorNamed(name);
  CheckKey(max_keypoints >= 1 && max_keypoints <= 65536, "max_keypoints", max_keypoints,
           "must be in [1, 65536]");
  CheckKey(nms_radius >= 0 && nms_radius <= 64, "nms_radius", nms_radius, "must be in [0, 64]");
  CheckKey(border >= 0, "border", border, "must be >= 0");
  CheckKey(threshold >= 0 && threshold < 1, "threshold", threshold, "must be in [0, 1)");
  CheckKey(cpu_conv != "gemm" || DetectorNamed(name).gemm_convolutions, "cpu_conv", cpu_conv,
           "needs a detector whose convolutions have that path (" + name + "'s have not)");
  CheckKey(cpu_conv != "gemm" || features::HasGemmConvolutions(), "cpu_conv", cpu_conv,
           "needs oneDNN's dnnl_sgemm, which this LibTorch does not export (use auto)");
  CheckKey(trainable == "none" || name == "superpoint", "trainable", trainable,
           "needs detector.name superpoint (" + name + " has no weights to train)");
  const bool known_aliked = aliked_model == "aliked-n16" || aliked_model == "aliked-t16" ||
                            aliked_model == "aliked-n16rot" || aliked_model == "aliked-n32";
  CheckKey(known_aliked, "aliked_model", aliked_model,
           "must be aliked-n16, aliked-t16, aliked-n16rot or aliked-n32");
  CheckKey(precision == "fp32" || precision == "bf16", "precision", precision,
           "must be fp32 or bf16");
  CheckKey(precision == "fp32" || HasBf16(name), "precision", precision,
           "bf16 is for " + Bf16Detectors() + " (" + name + " runs in fp32)");
  ResizeTarget();
}

}  // namespace srpose
