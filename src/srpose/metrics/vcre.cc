#include "srpose/metrics/vcre.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "srpose/core/error.h"
#include "srpose/geometry/pose.h"

namespace srpose::metrics {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Vector2d Project(const geometry::Camera& camera, const Eigen::Vector3d& X) {
  const Eigen::Vector3d x = camera.K * X;
  return {std::clamp(x.x() / x.z(), 0.0, static_cast<double>(camera.width)),
          std::clamp(x.y() / x.z(), 0.0, static_cast<double>(camera.height))};
}

}  // namespace

std::vector<Eigen::Vector3d> VirtualPoints() {
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 7; ++i) {
    for (int j = 0; j < 4; ++j) {
      for (int k = 0; k < 7; ++k)
        points.emplace_back(-0.9 + 0.3 * i, -0.45 + 0.3 * j, 1.8 + 0.3 * k);
    }
  }
  return points;
}

double Vcre(const geometry::Pose& estimate, const geometry::Pose& gt, const geometry::Camera& query,
            VcreResidual residual) {
  SRPOSE_CHECK(query.width > 0 && query.height > 0, "VCRE: image size must be positive, got ",
               query.width, "x", query.height);
  const Eigen::Matrix4d T_est =
      estimate.R.hasNaN() ? Eigen::Matrix4d::Identity() : estimate.Matrix();
  const Eigen::Matrix4d T_gt = gt.Matrix();
  const Eigen::Matrix4d M = residual == VcreResidual::kSrpose
                                ? Eigen::Matrix4d(T_est.inverse() * T_gt)
                                : Eigen::Matrix4d(T_est * T_gt.inverse());
  const auto points = VirtualPoints();
  double sum = 0;
  for (const auto& X : points) {
    const Eigen::Vector3d MX = (M * X.homogeneous()).hnormalized();
    sum += (Project(query, X) - Project(query, MX)).norm();
  }
  return sum / points.size();
}

MapFreeError MapFreePoseError(const geometry::Pose& estimate, const geometry::Pose& gt) {
  MapFreeError e;
  // Camera centres: the translations of the camera-to-world (inverse) poses.
  e.t_m = (estimate.Inverse().t - gt.Inverse().t).norm();
  const Eigen::Quaterniond q_est(estimate.R), q_gt(gt.R);
  const Eigen::Quaterniond rel = q_est.conjugate() * q_gt;
  const double s = rel.vec().norm() / rel.norm();
  e.rot_deg = 2.0 * std::asin(std::min(1.0, s)) * 180.0 / kPi;
  return e;
}

double MapFreePosePrecision(const std::vector<MapFreeError>& errors, size_t expected,
                            double max_t_m, double max_rot_deg) {
  SRPOSE_CHECK(expected >= errors.size() && expected > 0, "map-free precision: ", errors.size(),
               " estimates for ", expected, " expected queries");
  const auto n = std::count_if(errors.begin(), errors.end(), [&](const MapFreeError& e) {
    return e.t_m < max_t_m && e.rot_deg < max_rot_deg;
  });
  return static_cast<double>(n) / expected;
}

double VcrePrecision(const std::vector<double>& vcre_px, size_t expected, double max_px) {
  SRPOSE_CHECK(expected >= vcre_px.size() && expected > 0, "VCRE precision: ", vcre_px.size(),
               " values for ", expected, " expected queries");
  const auto n =
      std::count_if(vcre_px.begin(), vcre_px.end(), [&](double v) { return v < max_px; });
  return static_cast<double>(n) / expected;
}

}  // namespace srpose::metrics
