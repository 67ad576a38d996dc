// Batching of per-pair features into the model's PoseInput.
//
// Keypoint sets of different sizes are padded with zeros to the batch's largest set, and
// mask0 / mask1 [B, M] (true = real keypoint) say which rows are real. Intrinsics, image
// sizes, the view-0 box and the ground truth T_0to1 are stacked as float32.
#pragma once

#include <torch/types.h>

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "datasets/pair.h"
#include "srpose/model/srpose_model.h"

namespace srpose {

// One pair's features: keypoints [M_i, 2] (x, y) pixels of the original images and
// descriptors [M_i, D] float (D equal across the batch and the two views).
struct PairFeatures {
  torch::Tensor keypoints0, descriptors0;
  torch::Tensor keypoints1, descriptors1;
  Eigen::Matrix3d K0 = Eigen::Matrix3d::Identity(), K1 = Eigen::Matrix3d::Identity();
  int width0 = 0, height0 = 0, width1 = 0, height1 = 0;
  std::optional<Eigen::Vector4d> bbox0;
  Eigen::Matrix3d R_0to1 = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t_0to1 = Eigen::Vector3d::Zero();
};

// Takes K, image sizes, box and ground truth from the sample, features from the detector.
PairFeatures MakePairFeatures(const PairSample& sample, torch::Tensor keypoints0,
                              torch::Tensor descriptors0, torch::Tensor keypoints1,
                              torch::Tensor descriptors1);

struct PairBatch {
  PoseInput input;            // bbox0 defined only when every pair has a box
  torch::Tensor rotation;     // [B, 3, 3] ground-truth R_0to1
  torch::Tensor translation;  // [B, 3] ground-truth t_0to1
};

// Throws on an empty batch, mismatched descriptor widths or malformed shapes, naming the
// pair index; a box on some pairs but not all is refused too.
PairBatch Collate(const std::vector<PairFeatures>& pairs);

}  // namespace srpose
