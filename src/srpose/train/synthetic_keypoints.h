// Keypoint-level synthetic pairs (`data.name: synthetic_keypoints`): features without
// images, for fast training tests and curricula.
//
// A random 3-D point cloud in front of camera 0 is seen by two cameras with DIFFERENT
// random intrinsics and image sizes. Each 3-D point carries a random unit descriptor; a
// view observes it with pixel noise and descriptor noise. Views are filled up to
// `num_keypoints` with outliers (random pixel, random descriptor). The ground truth is
// T_0to1 = (R_0to1, t_0to1), X1 = R_0to1 X0 + t_0to1. Pair i of a split is a pure
// function of (seed, split, i).
#pragma once

#include <string>

#include "srpose/datasets/pair_features.h"
#include "srpose/datasets/synthetic_keypoints_options.h"

namespace srpose {

// Pair `index` of `split` (train | val | test).
PairFeatures MakeSyntheticKeypointPair(const SyntheticKeypointOptions& options,
                                       const std::string& split, size_t index);

}  // namespace srpose
