#include "srpose/api/public_types.h"

#include <opencv2/core/eigen.hpp>

namespace srpose {

cv::Matx33d ToMatx(const Eigen::Matrix3d& m) {
  cv::Matx33d out;
  cv::eigen2cv(m, out);
  return out;
}

Eigen::Matrix3d ToEigen(const cv::Matx33d& m) {
  Eigen::Matrix3d out;
  cv::cv2eigen(m, out);
  return out;
}

geometry::Pose PoseOf(const PoseResult& result) {
  geometry::Pose pose;
  pose.R = ToEigen(result.R_0to1);
  pose.t = Eigen::Vector3d(result.t_0to1[0], result.t_0to1[1], result.t_0to1[2]);
  return pose;
}

void SetPose(const geometry::Pose& pose, PoseResult* result) {
  result->R_0to1 = ToMatx(pose.R);
  result->t_0to1 = cv::Vec3d(pose.t.x(), pose.t.y(), pose.t.z());
}

}  // namespace srpose
