// Options of the sparse detector (config section `detector`).
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace srpose {

// The registered detectors' names (features/registry.h).
std::vector<std::string> DetectorChoices();

// Whether detector `name` runs under bf16 autocast with detector.precision bf16 (registry.h).
bool HasBf16(const std::string& name);

struct DetectorOptions {
  std::string name = "superpoint";  // one of features/registry.h's table
  // 1024 for training, 2048 for evaluation in the paper.
  int max_keypoints = 1024;
  // Minimum score (SuperPoint / ALIKED probability, DISK logit, SIFT / ORB response); SRPose
  // uses 0, which for ALIKED selects the released top-k path.
  double threshold = 0.0;
  // SuperPoint only: DISK (5x5 window) and ALIKED (radius 2) keep their released values,
  // SIFT and ORB do their own suppression.
  int nms_radius = 4;
  int border = 4;  // SuperPoint, SIFT, ORB: keypoints closer than this to a border are dropped
  // "WxH" (default 640x480 as the paper) or "none" to detect on the image as it is.
  std::string resize = "640x480";
  bool root_sift = false;
  // Weights: an srpose checkpoint with extractor tensors; empty = the model checkpoint's.
  std::string weights;
  // Empty: the device of the job it serves (training: trainer.device; infer / eval:
  // --device), the CPU otherwise.
  std::string device;
  // End to end training (srpose train): the SuperPoint weights the pose loss trains.
  // none keeps the detector frozen, as the paper does, and its features cached.
  std::string trainable = "none";
  // ALIKED variant (the released weight files aliked-t16.pth ... aliked-n32.pth).
  std::string aliked_model = "aliked-n16";
  // fp32, or bf16 for the detectors with HasBf16 (superpoint, disk): their convolutions under
  // autocast; scores, NMS, top-k, normalisation and descriptor sampling in float32
  // (core/precision.h).
  std::string precision = "fp32";
  // SuperPoint's float32 convolutions on the CPU: gemm (3x3 convolutions as oneDNN sgemm
  // products, features/conv_gemm.h), libtorch (LibTorch's oneDNN convolutions), or auto: gemm
  // where the CPU, under its SRPOSE_CPU_PROFILE, has no AVX-512 (measured 0.68x the time
  // there, docs/PERFORMANCE.md), libtorch elsewhere. Both agree to float32 rounding.
  std::string cpu_conv = "auto";

  template <class V>
  void Visit(V& v) {
    v.Choice("name", name, DetectorChoices(), "detector");
    v.Field("max_keypoints", max_keypoints, "keypoints kept per image (top-k by score)");
    v.Field("threshold", threshold, "minimum detection score");
    v.Field("nms_radius", nms_radius, "non-maximum suppression radius (pixels)");
    v.Field("border", border, "pixels removed at each border");
    v.Field("resize", resize, "WxH to detect on a resized copy, or none");
    v.Field("root_sift", root_sift, "SIFT: RootSIFT descriptors");
    v.Field("weights", weights, "checkpoint with SuperPoint weights (default: the model's)");
    v.Field("device", device, "cpu, cuda or cuda:N (empty: the job's device)");
    v.Choice("trainable", trainable, {"none", "descriptor_head", "all"},
             "train SuperPoint with the pose loss: none (frozen, cached features), "
             "descriptor_head (convDa, convDb) or all (encoder too; scores stay frozen)");
    v.Choice("aliked_model", aliked_model,
             {"aliked-n16", "aliked-t16", "aliked-n16rot", "aliked-n32"}, "ALIKED variant");
    v.Choice("precision", precision, {"fp32", "bf16"},
             "fp32, or bf16 (superpoint, disk: convolutions in bfloat16 where the CPU has it)");
    v.Choice("cpu_conv", cpu_conv, {"auto", "gemm", "libtorch"},
             "superpoint's fp32 CPU convolutions: gemm (sgemm products), libtorch (oneDNN's "
             "convolutions), or auto (gemm without AVX-512)");
  }
  void Check() const;
  // Parsed resize target; {0, 0} for "none".
  std::pair<int, int> ResizeTarget() const;
  // The registered detector's width: superpoint 256, sift 128, orb 256, disk 128, aliked
  // 128 (aliked-t16 64).
  int DescriptorDim() const;
  // Whether the detector runs a network whose weights it needs (superpoint, disk, aliked).
  bool HasWeights() const;
  // `device`, the CPU when it is empty.
  std::string DeviceName() const { return device.empty() ? "cpu" : device; }
  // Whether the detector's float32 CPU convolutions run as sgemm products (cpu_conv resolved
  // for this detector, this CPU and its profile; false off the CPU or for a detector
  // without that path).
  bool GemmConvolutions() const;
  // The same as the cpu_conv value that names it: "gemm" or "libtorch".
  std::string CpuConvKernels() const;
  // The fields that change the detector's output as one string (device, trainable and the
  // weights path left out: a detector adds a hash of the weights themselves); the cache keys on it.
  std::string Fingerprint() const;
};

}  // namespace srpose
