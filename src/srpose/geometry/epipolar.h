// Two-view epipolar geometry of a relative pose T_0to1 (x1 = R x0 + t, pose.h).
//
// E = [t]x R, so that x1n^T E x0n = 0 for the normalised coordinates (K^-1 (u, v, 1)) of
// one 3-D point seen in both views; F = K1^-T E K0^-1 for pixels. The line of a pixel x0
// in image 1 is l1 = F x0, the line of x1 in image 0 is l0 = F^T x1 (a u + b v + c = 0).
#pragma once

#include <Eigen/Core>

#include "srpose/geometry/pose.h"

namespace srpose::geometry {

// [v]x: Skew(v) * w = v x w.
Eigen::Matrix3d Skew(const Eigen::Vector3d& v);
Eigen::Matrix3d EssentialMatrix(const Pose& T_0to1);
Eigen::Matrix3d FundamentalMatrix(const Pose& T_0to1, const Eigen::Matrix3d& K0,
                                  const Eigen::Matrix3d& K1);

}  // namespace srpose::geometry
