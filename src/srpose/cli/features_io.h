// Reading model inputs from a features npz (the names of reference/parity_small_io.npz).
#pragma once

#include <string>

#include "srpose/model/srpose_model.h"

namespace srpose::cli {

// keypoints0/1 [B,M,2] or [M,2], descriptors0/1, intrinsics0/1 [B,3,3] or [3,3], optional
// bbox0 [B,4] or [4]; float32 or float64. Anything else is refused naming the array.
PoseInput ReadFeaturesNpz(const std::string& path);

}  // namespace srpose::cli
