// Rotation utilities on batched LibTorch tensors.
//
// Pose convention (all of srpose): T_0to1 = (R, t) maps a point from camera-0 coordinates
// to camera-1 coordinates, X1 = R * X0 + t; this is cam1_from_cam0.
#pragma once

#include <torch/types.h>

namespace srpose::geometry {

// [B, 6] -> [B, 3, 3]: Gram-Schmidt of the two 3-vectors a = r[0:3], b = r[3:6]
// (Zhou et al. 2019): x = a/|a|, z = x x b / |x x b|, y = z x x; R = [x y z] as COLUMNS.
torch::Tensor Rotation6dToMatrix(const torch::Tensor& r6);

// Clip bound the released training code applies to cosines before arccos.
constexpr double kCosClip = 0.99999;

// Angle between rotations, radians, [B]: arccos(clip((tr(R^T R_gt) - 1) / 2, +-clip)).
torch::Tensor RotationAngle(const torch::Tensor& R, const torch::Tensor& R_gt,
                            double clip = kCosClip);
// Angle between vectors, radians, [B] (norms clamped at 1e-8 as F.cosine_similarity).
torch::Tensor VectorAngle(const torch::Tensor& a, const torch::Tensor& b, double clip = kCosClip);

}  // namespace srpose::geometry
