#include "srpose/geometry/epipolar.h"

#include <Eigen/LU>

namespace srpose::geometry {

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

Eigen::Matrix3d EssentialMatrix(const Pose& T_0to1) { return Skew(T_0to1.t) * T_0to1.R; }

Eigen::Matrix3d FundamentalMatrix(const Pose& T_0to1, const Eigen::Matrix3d& K0,
                                  const Eigen::Matrix3d& K1) {
  return K1.inverse().transpose() * EssentialMatrix(T_0to1) * K0.inverse();
}

}  // namespace srpose::geometry
