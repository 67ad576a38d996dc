#include "srpose/geometry/pose.h"

#include <Eigen/Geometry>
#include <Eigen/LU>

#include "srpose/core/error.h"
#include "srpose/geometry/rotation.h"

namespace srpose::geometry {

Pose Pose::Inverse() const {
  Pose inverse;
  inverse.R = R.transpose();
  // Written as -R^T t on the transposed view: Eigen sums other forms in another order, and
  // this is the one the renderer's camera centres and the loaders have always computed.
  inverse.t = -R.transpose() * t;
  return inverse;
}

Eigen::Matrix4d Pose::Matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = R;
  m.topRightCorner<3, 1>() = t;
  return m;
}

Pose PoseFromMatrix(const Eigen::Matrix4d& m) {
  Pose pose;
  pose.R = m.topLeftCorner<3, 3>();
  pose.t = m.topRightCorner<3, 1>();
  return pose;
}

Pose operator*(const Pose& c_from_b, const Pose& b_from_a) {
  Pose c_from_a;
  c_from_a.R = c_from_b.R * b_from_a.R;
  c_from_a.t = c_from_b.R * b_from_a.t + c_from_b.t;
  return c_from_a;
}

Pose RelativePose(const Pose& cam0_from_world, const Pose& cam1_from_world) {
  // cam1_from_world * cam0_from_world^-1 written out: R = R1 R0^T, t = t1 - R t0 (one
  // product fewer than composing with the inverse).
  Pose T_0to1;
  T_0to1.R = cam1_from_world.R * cam0_from_world.R.transpose();
  T_0to1.t = cam1_from_world.t - T_0to1.R * cam0_from_world.t;
  return T_0to1;
}

Pose LookAt(const Eigen::Vector3d& center, const Eigen::Vector3d& target, double roll) {
  const Eigen::Vector3d z = (target - center).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();  // right
  const Eigen::Vector3d y = z.cross(x);                                      // down
  Eigen::Matrix3d world_from_cam;
  world_from_cam << x, y, z;
  world_from_cam = world_from_cam * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ());
  // The camera at `center`: cam_from_world = (R^T, -R^T center).
  Pose cam_from_world;
  cam_from_world.R = world_from_cam.transpose();
  cam_from_world.t = -cam_from_world.R * center;
  return cam_from_world;
}

Pose RoundedToFloat32(const Pose& pose) {
  return {pose.R.cast<float>().cast<double>(), pose.t.cast<float>().cast<double>()};
}

bool IsFinite(const Pose& pose) { return pose.R.allFinite() && pose.t.allFinite(); }

void CheckPose(const Pose& pose, const std::string& source) {
  SRPOSE_CHECK(IsFinite(pose), source, ": pose is not finite");
  SRPOSE_CHECK(IsRotation(pose.R), source, ": not a rotation matrix (det ", pose.R.determinant(),
               ", max |R^T R - I| ", OrthogonalityError(pose.R), ")");
}

}  // namespace srpose::geometry
