// Batching of per-pair features and ground truth for training and validation: the input
// through model/pose_input.h (padding, masks, K, image sizes, box: the same path as
// inference), the ground truth T_0to1 stacked as float32.
#pragma once

#include <torch/types.h>

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "datasets/pair.h"
#include "srpose/geometry/pose.h"
#include "srpose/model/pose_input.h"

namespace srpose {

// One pair's features: keypoints [M_i, 2] (x, y) pixels of the original images and
// descriptors [M_i, D] float (D equal across the batch and the two views).
struct PairFeatures {
  torch::Tensor keypoints0, descriptors0;
  torch::Tensor keypoints1, descriptors1;
  Eigen::Matrix3d K0 = Eigen::Matrix3d::Identity(), K1 = Eigen::Matrix3d::Identity();
  int width0 = 0, height0 = 0, width1 = 0, height1 = 0;
  std::optional<Eigen::Vector4d> bbox0;
  geometry::Pose T_0to1;  // ground truth, cam1_from_cam0

  RegressorPair ToRegressorPair() const;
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

// Throws as MakePoseInput does (empty batch, malformed or mismatched features, a box on
// some pairs but not all), naming the pair.
PairBatch Collate(const std::vector<PairFeatures>& pairs);

}  // namespace srpose
