// One training / evaluation pair and the dataset interface every loader implements.
//
// Conventions (srpose/geometry/pose.h, docs/DATA.md 1.2): T_0to1 = cam1_from_cam0 maps
// camera-0 coordinates to camera-1 coordinates, X1 = R X0 + t. K0 / K1 are the
// intrinsics of the ORIGINAL images (the detector may run on a resized copy and scales
// its keypoints back). Translation is in metres except on MegaDepth (SfM units).
#pragma once

#include <torch/types.h>

#include <Eigen/Core>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "srpose/geometry/camera.h"
#include "srpose/geometry/pose.h"

namespace srpose {

struct PairView {
  std::string image_path;   // absolute, or empty when the image is rendered in memory
  std::string name;         // path relative to the dataset root (docs/DATA.md 1.1 pair_names)
  cv::Mat image;            // decoded 8-bit BGR, filled by loaders that render or on request
  geometry::Camera camera;  // K and size of the original image
  cv::Mat depth;            // optional CV_32F metres (0 = unknown), same size as the image
  std::string depth_path;   // optional depth file on disk (baselines only; not read by loaders)
  // Precomputed features (data.name features: no image): [N, 2] keypoints in pixels of the
  // original image and [N, D] descriptors, float32; undefined for datasets of images.
  torch::Tensor keypoints, descriptors;
};

struct PairSample {
  std::string id;     // unique within the split, e.g. "scene0707_00/15_30"
  std::string scene;  // the subset the pair belongs to (per-scene sampling, reports)
  PairView view0, view1;
  geometry::Pose T_0to1;  // cam1_from_cam0
  bool metric = true;     // false: translation in arbitrary SfM units (MegaDepth)
  // Object task: box (x0, y0, x1, y1) in view-0 pixels, inclusive; model points (object
  // frame, metres) for ADD / ADD-S (docs/DATA.md 9.4).
  std::optional<Eigen::Vector4d> bbox0;
  std::vector<Eigen::Vector3d> object_points;
  // Photometric training augmentation applies to both views (docs/DATA.md 1.5, 8): set by
  // the Matterport and map-free loaders in the train split when data.augment is on.
  bool augment = false;
};

// LibTorch-style random-access dataset: Get(i) for i < Size(). Pairs are grouped into
// subsets (scenes) for the per-scene epoch sampler (docs/DATA.md 1.4).
class PairDataset {
 public:
  virtual ~PairDataset() = default;
  virtual size_t Size() const = 0;
  virtual PairSample Get(size_t index) const = 0;
  // [begin, end) index ranges, one per subset, in concatenation order; default: one subset.
  virtual std::vector<std::pair<size_t, size_t>> Subsets() const { return {{0, Size()}}; }
  // Draws per subset and epoch of the training sampler (docs/DATA.md 1.4); 0 = no subset
  // sampler, the epoch is a plain shuffle of every pair (Matterport, val / test splits).
  virtual int SamplesPerSubset() const { return 0; }
};

// Builds the loader named by options.name for split "train", "val" or "test"; throws
// srpose::Error naming the file and the reason when the layout is incomplete or a file is
// malformed, and when the split is empty.
struct DataOptions;
std::unique_ptr<PairDataset> MakeDataset(const DataOptions& options, const std::string& split);

}  // namespace srpose
