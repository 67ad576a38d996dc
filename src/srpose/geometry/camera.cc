#include "srpose/geometry/camera.h"

#include "srpose/core/error.h"

namespace srpose::geometry {

Eigen::Matrix3d MakeK(double fx, double fy, double cx, double cy) {
  Eigen::Matrix3d K;
  K << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return K;
}

void CheckIntrinsics(const Eigen::Matrix3d& K, const std::string& source) {
  SRPOSE_CHECK(K.allFinite(), source, " contains NaN or infinite values (fx ", K(0, 0), ", fy ",
               K(1, 1), ", cx ", K(0, 2), ", cy ", K(1, 2), ")");
  SRPOSE_CHECK(K(2, 0) == 0 && K(2, 1) == 0 && K(2, 2) == 1, source,
               ": last row must be (0, 0, 1), got (", K(2, 0), ", ", K(2, 1), ", ", K(2, 2), ")");
  SRPOSE_CHECK(K(1, 0) == 0 && K(0, 0) > 0 && K(1, 1) > 0, source,
               " is singular or not an intrinsic matrix: need fx > 0, fy > 0 and K[1][0] = 0 "
               "(got fx ",
               K(0, 0), ", fy ", K(1, 1), ", K[1][0] ", K(1, 0), ")");
}

}  // namespace srpose::geometry
