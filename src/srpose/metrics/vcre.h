// Virtual-correspondence reprojection error (VCRE) and the map-free benchmark metrics
// (docs/DATA.md 9.5, 9.6). Poses are T_0to1 = [R | t] (cam1_from_cam0, world-to-camera form
// with the reference image as the world).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "srpose/geometry/camera.h"
#include "srpose/geometry/pose.h"

namespace srpose::metrics {

// The 7 x 4 x 7 grid of virtual points in camera coordinates (metres): x in -0.9..0.9,
// y in {-0.45, -0.15, 0.15, 0.45}, z in 1.8..3.6, steps 0.3; 196 points, x slowest.
std::vector<Eigen::Vector3d> VirtualPoints();

// Which residual transform M moves the virtual points:
//  kSrpose:    M = T_est^-1 T_gt (SRPose feeds T_0to1 directly, 9.5);
//  kBenchmark: M = T_est T_gt^-1 (the benchmark's camera-to-world form C_est^-1 C_gt).
enum class VcreResidual { kSrpose, kBenchmark };

// VCRE in pixels: mean over the virtual points X of ||project(X) - project(M X)||, with
// project(X) = (K X)_xy / (K X)_z clamped to the image (u in [0, W], v in [0, H]); the
// camera is view 1's (the query). A prediction whose R contains NaN is replaced by the
// identity (T_est = I).
double Vcre(const geometry::Pose& estimate, const geometry::Pose& gt, const geometry::Camera& query,
            VcreResidual residual = VcreResidual::kSrpose);

// Map-free benchmark errors of one query (camera-to-world comparison, 9.6).
struct MapFreeError {
  double t_m = 0;      // || c_est - c_gt ||, camera centres c = -R^T t
  double rot_deg = 0;  // quaternion angle, 2 asin(|vec(conj(q_est) q_gt)|)
};
MapFreeError MapFreePoseError(const geometry::Pose& estimate, const geometry::Pose& gt);

// Fraction of `expected` queries with t_m < max_t_m and rot_deg < max_rot_deg (both strict);
// queries without an estimate count in the denominator (expected >= errors.size()).
double MapFreePosePrecision(const std::vector<MapFreeError>& errors, size_t expected,
                            double max_t_m = 0.25, double max_rot_deg = 5.0);
// Fraction of `expected` queries with VCRE < max_px (strict; missing ones count as misses).
double VcrePrecision(const std::vector<double>& vcre_px, size_t expected, double max_px = 90.0);

}  // namespace srpose::metrics
