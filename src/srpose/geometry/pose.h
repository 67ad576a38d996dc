// The one pose type of srpose and its convention, written once.
//
// A Pose named b_from_a maps a point from frame a to frame b: x_b = R x_a + t. The relative
// pose of a pair is T_0to1 = cam1_from_cam0, x1 = R_0to1 x0 + t_0to1; for two cameras
// with extrinsics cam0_from_world and cam1_from_world, T_0to1 = cam1_from_world *
// cam0_from_world^-1 (RelativePose). Object datasets use cam_from_object the same way.
// Translation is in the units of the data (metres, SfM units on MegaDepth).
#pragma once

#include <Eigen/Core>
#include <string>

namespace srpose::geometry {

struct Pose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();

  Eigen::Vector3d operator()(const Eigen::Vector3d& x) const { return R * x + t; }
  Pose Inverse() const;
  // [R t; 0 0 0 1].
  Eigen::Matrix4d Matrix() const;
};

// The top 3x4 of a 4x4 matrix (the last row is not read).
Pose PoseFromMatrix(const Eigen::Matrix4d& m);
// Composition: (c_from_b * b_from_a)(x) = c_from_b(b_from_a(x)).
Pose operator*(const Pose& c_from_b, const Pose& b_from_a);
// T_0to1 = cam1_from_world * cam0_from_world^-1.
Pose RelativePose(const Pose& cam0_from_world, const Pose& cam1_from_world);

// cam_from_world of a camera at `center` whose optical axis (+z) passes through `target`:
// image x along the horizontal (world +z is up) and to the right, image y down, then
// rolled by `roll` radians about the optical axis. The axis must not be vertical.
Pose LookAt(const Eigen::Vector3d& center, const Eigen::Vector3d& target, double roll);

// R and t rounded to float32 (the precision of the released loaders' tensors).
Pose RoundedToFloat32(const Pose& pose);

// Whether R and t are finite (a failed solver or model leaves NaN).
bool IsFinite(const Pose& pose);

// Throws "<source>: pose is not finite" or "<source>: not a rotation matrix (...)" unless
// R is a proper rotation (IsRotation) and t is finite.
void CheckPose(const Pose& pose, const std::string& source);

}  // namespace srpose::geometry
