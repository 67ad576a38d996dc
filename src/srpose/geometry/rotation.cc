#include "srpose/geometry/rotation.h"

#include <torch/torch.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

namespace srpose::geometry {

torch::Tensor Rotation6dToMatrix(const torch::Tensor& r6) {
  const auto a = r6.narrow(-1, 0, 3);
  const auto b = r6.narrow(-1, 3, 3);
  const auto x = a / a.norm(2, -1, true).clamp_min(1e-8);
  auto z = torch::cross(x, b, -1);
  z = z / z.norm(2, -1, true).clamp_min(1e-8);
  const auto y = torch::cross(z, x, -1);
  return torch::stack({x, y, z}, -1);
}

torch::Tensor RotationAngle(const torch::Tensor& R, const torch::Tensor& R_gt, double clip) {
  const auto prod = torch::matmul(R.transpose(-2, -1), R_gt);
  const auto trace = prod.diagonal(0, -2, -1).sum(-1);
  return torch::acos(((trace - 1.0) / 2.0).clamp(-clip, clip));
}

torch::Tensor VectorAngle(const torch::Tensor& a, const torch::Tensor& b, double clip) {
  const auto cos = torch::cosine_similarity(a, b, -1, 1e-8);
  return torch::acos(cos.clamp(-clip, clip));
}

Eigen::Matrix3d QuaternionToMatrix(double w, double x, double y, double z) {
  const double n = std::sqrt(w * w + x * x + y * y + z * z);
  if (n == 0) return Eigen::Matrix3d::Identity();
  return Eigen::Quaterniond(w / n, x / n, y / n, z / n).toRotationMatrix();
}

Eigen::Vector4d MatrixToQuaternion(const Eigen::Matrix3d& R) {
  Eigen::Quaterniond q(R);
  q.normalize();  // a predicted R is orthonormal only up to rounding
  const double sign = q.w() < 0 ? -1.0 : 1.0;
  return sign * Eigen::Vector4d(q.w(), q.x(), q.y(), q.z());
}

Eigen::Matrix3d AxisAngleToMatrix(const Eigen::Vector3d& rvec) {
  const double angle = rvec.norm();
  if (angle < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, rvec / angle).toRotationMatrix();
}

Eigen::Vector3d MatrixToAxisAngle(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  if (aa.angle() < 1e-12) return Eigen::Vector3d::Zero();
  return aa.angle() * aa.axis();
}

double RotationAngleDeg(const Eigen::Matrix3d& R_a, const Eigen::Matrix3d& R_b) {
  return RotationAngleDeg(R_a.transpose() * R_b);
}

double RotationAngleDeg(const Eigen::Matrix3d& R) {
  return std::acos(std::clamp((R.trace() - 1) / 2, -1.0, 1.0)) * 180.0 / M_PI;
}

double OrthogonalityError(const Eigen::Matrix3d& R) {
  return (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
}

bool IsRotation(const Eigen::Matrix3d& R, double tol) {
  return R.allFinite() && OrthogonalityError(R) <= tol && R.determinant() > 0;
}

}  // namespace srpose::geometry
