// Batching of per-pair features and ground truth for training and validation: the input
// through model/pose_input.h (padding, masks, K, image sizes, box: the same path as
// inference), the ground truth T_0to1 stacked as float32.
#pragma once

#include <torch/types.h>

#include <utility>
#include <vector>

#include "srpose/datasets/pair_features.h"
#include "srpose/model/pose_input.h"

namespace srpose {

// The regressor's view of a pair: its features and cameras, without the ground truth.
RegressorPair ToRegressorPair(const PairFeatures& pair);

// The rotations [B, 3, 3] and translations [B, 3] of `poses` as float32 tensors: the
// released batches' ground truth (exact for poses a float32 model gave).
std::pair<torch::Tensor, torch::Tensor> PoseTensors(const std::vector<geometry::Pose>& poses);

struct PairBatch {
  PoseInput input;            // bbox0 defined only when every pair has a box
  torch::Tensor rotation;     // [B, 3, 3] ground-truth R_0to1
  torch::Tensor translation;  // [B, 3] ground-truth t_0to1
};

// Throws as MakePoseInput does (empty batch, malformed or mismatched features, a box on
// some pairs but not all), naming the pair.
PairBatch Collate(const std::vector<PairFeatures>& pairs);

}  // namespace srpose
