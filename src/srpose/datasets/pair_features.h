// One pair's features with what the regressor and the loss need beside them: the cameras
// and the ground truth. Detected from a PairSample (train's feature sources), generated
// (keypoint-level synthetic pairs) or read from a pair file (data.name features).
#pragma once

#include <torch/types.h>

#include <Eigen/Core>
#include <optional>

#include "srpose/datasets/pair.h"
#include "srpose/geometry/camera.h"
#include "srpose/geometry/pose.h"

namespace srpose {

// Keypoints [M_i, 2] (x, y) pixels of the original images and descriptors [M_i, D] float
// (D equal across a batch and the two views).
struct PairFeatures {
  torch::Tensor keypoints0, descriptors0;
  torch::Tensor keypoints1, descriptors1;
  geometry::Camera camera0, camera1;  // K and size of the original images
  std::optional<Eigen::Vector4d> bbox0;
  geometry::Pose T_0to1;  // ground truth, cam1_from_cam0
};

// Takes K, image sizes, box and ground truth from the sample, features from the detector.
PairFeatures MakePairFeatures(const PairSample& sample, torch::Tensor keypoints0,
                              torch::Tensor descriptors0, torch::Tensor keypoints1,
                              torch::Tensor descriptors1);

}  // namespace srpose
