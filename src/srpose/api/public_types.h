// The public API's OpenCV types (srpose/srpose.h) and srpose's own (srpose/geometry/),
// converted here and nowhere else: every layer below the API passes geometry::Pose and
// geometry::Camera; the CLI and the Python module convert what users hand them once.
#pragma once

#include <Eigen/Core>
#include <opencv2/core/matx.hpp>

#include "srpose/geometry/pose.h"
#include "srpose/srpose.h"

namespace srpose {

cv::Matx33d ToMatx(const Eigen::Matrix3d& m);
Eigen::Matrix3d ToEigen(const cv::Matx33d& m);

// A result's (R_0to1, t_0to1) and back.
geometry::Pose PoseOf(const PoseResult& result);
void SetPose(const geometry::Pose& pose, PoseResult* result);

}  // namespace srpose
