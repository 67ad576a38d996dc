// Pinhole intrinsics: K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] of the ORIGINAL image, in
// pixels with (0, 0) the centre of the top-left pixel. A detector that runs on a resized
// copy scales its keypoints back, so K never changes with the detector's resize.
#pragma once

#include <Eigen/Core>
#include <string>

namespace srpose::geometry {

// A view's camera: the intrinsics and size of its original image.
struct Camera {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  int width = 0, height = 0;  // pixels; 0 = unknown
};

Eigen::Matrix3d MakeK(double fx, double fy, double cx, double cy);

// Throws naming `source` unless K is finite, its last row is (0, 0, 1), fx > 0, fy > 0 and
// K(1, 0) = 0; each message shows the offending values.
void CheckIntrinsics(const Eigen::Matrix3d& K, const std::string& source);

}  // namespace srpose::geometry
