// Rotations: conversions between representations and angles between rotations.
//
// Matrices act on column vectors (x' = R x). Quaternions are Hamilton, stored (w, x, y,
// z); axis-angle vectors (Rodrigues) are the unit axis times the angle in radians. The
// torch functions work on batches ([B, ...]) and are differentiable; the Eigen ones serve
// loaders, metrics and baselines. Pose convention: srpose/geometry/pose.h.
#pragma once

#include <torch/types.h>

#include <Eigen/Core>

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

// Unit quaternion (w, x, y, z) -> matrix, normalised first; the zero quaternion maps to
// the identity.
Eigen::Matrix3d QuaternionToMatrix(double w, double x, double y, double z);
// Matrix -> unit quaternion (w, x, y, z) with w >= 0 (q and -q are the same rotation).
Eigen::Vector4d MatrixToQuaternion(const Eigen::Matrix3d& R);
// Axis-angle (Rodrigues) vector <-> matrix; angles below 1e-12 give the identity / zero.
Eigen::Matrix3d AxisAngleToMatrix(const Eigen::Vector3d& rvec);
Eigen::Vector3d MatrixToAxisAngle(const Eigen::Matrix3d& R);

// Angle of R_a^T R_b in degrees, arccos(clip((tr - 1) / 2, -1, 1)), in [0, 180].
double RotationAngleDeg(const Eigen::Matrix3d& R_a, const Eigen::Matrix3d& R_b);
// Angle of R itself (from the identity), degrees.
double RotationAngleDeg(const Eigen::Matrix3d& R);

// max |R^T R - I|.
double OrthogonalityError(const Eigen::Matrix3d& R);
// True when R is finite, orthonormal to `tol` (OrthogonalityError) and det(R) > 0.
bool IsRotation(const Eigen::Matrix3d& R, double tol = 1e-3);

}  // namespace srpose::geometry
