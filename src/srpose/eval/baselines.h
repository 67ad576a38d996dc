// Matcher baselines on the same pairs as SRPose (docs/DATA.md 9.8): mutual nearest
// neighbours on descriptors, then either
//  * the essential matrix by RANSAC (OpenCV findEssentialMat) on NORMALISED coordinates
//    x_n = K^-1 x, with the pixel threshold divided by the mean focal length, and
//    recoverPose; the translation is a unit direction (only its angle is scored), or
//  * for the object task with depth, the matched points lifted to 3-D in both cameras and
//    a RANSAC orthogonal Procrustes fit (metric R_0to1, t_0to1).
// Poses are T_0to1 = cam1_from_cam0: X1 = R X0 + t.
#pragma once

#include <torch/types.h>

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <utility>
#include <vector>

#include "srpose/geometry/pose.h"

namespace srpose::eval {

// Index pairs (i0, i1) whose descriptors are each other's nearest neighbour (L2), sorted
// by i0. ratio > 0 also requires d(best) < ratio * d(second best) in both directions.
std::vector<std::pair<int, int>> MutualNearestNeighbours(const torch::Tensor& descriptors0,
                                                         const torch::Tensor& descriptors1,
                                                         double ratio = 0.0);

struct EssentialOptions {
  double pixel_threshold = 0.5;
  double confidence = 0.99999;
  int max_iterations = 1000;
  uint64_t seed = 0;  // OpenCV's RANSAC sampler is re-seeded with it before every call
};

struct PoseEstimate {
  bool ok = false;
  geometry::Pose pose;  // T_0to1
  int inliers = 0;
  std::vector<uint8_t> inlier_mask;  // per correspondence
};

// points0[i] <-> points1[i] in pixels of images 0 and 1. Fewer than 5 correspondences or
// a degenerate configuration gives ok = false. When findEssentialMat returns several
// solutions, the one with the most recoverPose inliers is kept.
PoseEstimate EstimateEssentialPose(const std::vector<Eigen::Vector2d>& points0,
                                   const std::vector<Eigen::Vector2d>& points1,
                                   const Eigen::Matrix3d& K0, const Eigen::Matrix3d& K1,
                                   const EssentialOptions& options);

// Least-squares rigid transform (Kabsch / orthogonal Procrustes, det(R) = +1) with
// X1 ~ R X0 + t; needs 3 non-collinear points.
PoseEstimate FitRigid(const std::vector<Eigen::Vector3d>& X0,
                      const std::vector<Eigen::Vector3d>& X1);

struct ProcrustesOptions {
  double inlier_m = 0.01;
  int iterations = 200;
  uint64_t seed = 0;
};
// RANSAC over 3-point samples, then a refit on the inliers of the best sample.
PoseEstimate EstimateProcrustesPose(const std::vector<Eigen::Vector3d>& X0,
                                    const std::vector<Eigen::Vector3d>& X1,
                                    const ProcrustesOptions& options);

// Camera-frame point of pixel (x, y) at the depth map's value (CV_32F metres, nearest
// pixel); false when outside the map or the depth is not positive.
bool Backproject(const cv::Mat& depth, const Eigen::Matrix3d& K, const Eigen::Vector2d& pixel,
                 Eigen::Vector3d* point);

}  // namespace srpose::eval
