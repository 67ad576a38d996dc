// The detectors srpose knows: one table, from which the config's choice list, the checks,
// the descriptor widths, MakeDetector, `srpose detect` and the per-detector `srpose bench`
// kinds all follow. A built-in detector is one entry in registry.cc; another (a plugin, a
// test) is added with RegisterDetector at static initialisation.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "srpose/features/detector.h"

namespace srpose {

struct DetectorSpec {
  std::string name;
  std::string summary;  // one line for help texts
  // Descriptor width of a detector with these options (e.g. aliked-t16 gives 64).
  std::function<int(const DetectorOptions&)> descriptor_dim;
  // Runs a network whose weights it needs (detector.weights or the checkpoint's extractor).
  bool needs_weights = false;
  // Runs under bf16 autocast with detector.precision bf16.
  bool bf16 = false;
  std::function<std::unique_ptr<Detector>(const DetectorOptions&, const TensorMap&)> make;
  // FLOPs of one detection on a width x height image keeping `keypoints`; unset: not counted.
  std::function<double(const DetectorOptions&, int width, int height, int64_t keypoints)> flops;
  // Seeded random weights of the released shapes (timing without a checkpoint); unset for a
  // detector without weights.
  std::function<TensorMap(const DetectorOptions&)> random_weights;
  // The option that picks the network's variant (aliked: detector.aliked_model), reported by
  // `srpose bench`; unset when there is one.
  std::function<std::string(const DetectorOptions&)> variant;
  // Its float32 CPU convolutions can run as sgemm products (detector.cpu_conv).
  bool gemm_convolutions = false;
};

// The table (core/registry.h): every detector, the built-in ones first.
const std::vector<DetectorSpec>& Detectors();
// The entry named `name`, or nullptr.
const DetectorSpec* FindDetector(const std::string& name);
// The entry named `name`; throws ConfigError("name", ...) listing the known names.
const DetectorSpec& DetectorNamed(const std::string& name);
std::vector<std::string> DetectorNames();
// "superpoint, sift, orb, disk or aliked" (with any registered ones).
std::string DetectorNameList();

// Adds `spec` to the table; call it from a file-scope initialiser
// (`const bool registered = RegisterDetector({...});`). Throws on a name taken, an entry
// without name, descriptor_dim or make, or a table already read.
bool RegisterDetector(DetectorSpec spec);

}  // namespace srpose
