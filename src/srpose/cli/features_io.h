// Reading model inputs from a features npz (the names of tests/data/parity_small_io.npz).
#pragma once

#include <string>
#include <vector>

#include "srpose/model/pose_input.h"

namespace srpose::cli {

// keypoints0/1 [B,M,2] or [M,2], descriptors0/1, intrinsics0/1 [B,3,3] or [3,3], optional
// bbox0 [B,4] or [4] and image_size0/1 [B,2] or [2] (w, h of the original images, which
// checkpoints trained without intrinsic calibration need); float32 or float64. Arrays with
// one row serve every pair. Anything else is refused naming the file and the array.
std::vector<RegressorPair> ReadFeaturesNpz(const std::string& path);

}  // namespace srpose::cli
