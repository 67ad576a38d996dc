// The one way from features to the regressor's input (PoseInput), for every caller: the
// C++ API, `srpose infer`, `eval`, `bench`, training batches and validation.
//
// A pair is two views (keypoints in ORIGINAL pixels, descriptors, K of the original image,
// the image size when known) and, for the object task, the view-0 box. Batches of more
// than one pair are padded with zeros to the largest keypoint set and get mask0 / mask1
// (true = real keypoint); a single pair needs no mask. Image sizes are set when every view
// knows its size: the model needs them without intrinsic calibration (the keypoints are
// then scaled to [-1, 1] by the image size) and CheckPoseInput says so otherwise.
#pragma once

#include <torch/types.h>

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "srpose/geometry/camera.h"
#include "srpose/geometry/pose.h"
#include "srpose/model/srpose_model.h"

namespace srpose {

struct RegressorView {
  torch::Tensor keypoints;    // [M, 2] (x, y) pixels of the original image
  torch::Tensor descriptors;  // [M, D] float
  geometry::Camera camera;    // K and size of the original image (size 0 = unknown)
};

struct RegressorPair {
  RegressorView view0, view1;
  std::optional<Eigen::Vector4d> box0;  // (x0, y0, x1, y1) pixels of view 0, inclusive
};

// Throws on an empty batch, malformed or mismatched features and a box on some pairs but
// not all, naming the pair and view. The result is float32 on `device`.
PoseInput MakePoseInput(const std::vector<RegressorPair>& pairs,
                        torch::Device device = torch::kCPU);

// Every tensor field of `in` (undefined ones too), for whoever moves or waits on a whole
// input: the one list of them.
std::vector<torch::Tensor*> PoseInputTensors(PoseInput& in);

// A [3, 3] float32 tensor of a matrix.
torch::Tensor MatrixTensor(const Eigen::Matrix3d& m);

// The B poses of rotation [B, 3, 3] and translation [B, 3] (any device, float type), copied
// to the host once.
std::vector<geometry::Pose> PosesFromTensors(const torch::Tensor& rotation,
                                             const torch::Tensor& translation);

}  // namespace srpose
