#include "srpose/metrics/vcre.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "srpose/core/error.h"

namespace srpose::metrics {
namespace {

constexpr double kPi = 3.14159265358979323846;
const Eigen::Matrix3d kI = Eigen::Matrix3d::Identity();

// f = 400, principal point (270, 360) of a 540 x 720 image: every virtual point and every
// point shifted by 0.1 m in x projects inside the image (u = 400 x / z + 270 with
// |x| <= 1.0, z >= 1.8 stays within [48, 492]), so the clamp does not act.
geometry::Camera K() {
  geometry::Camera camera;
  camera.K << 400, 0, 270, 0, 400, 360, 0, 0, 1;
  camera.width = 540, camera.height = 720;
  return camera;
}

TEST(Vcre, GridHas196PointsOnTheDocumentedLattice) {
  const auto points = VirtualPoints();
  ASSERT_EQ(points.size(), 196u);
  EXPECT_NEAR(points.front().x(), -0.9, 1e-12);
  EXPECT_NEAR(points.front().y(), -0.45, 1e-12);
  EXPECT_NEAR(points.front().z(), 1.8, 1e-12);
  EXPECT_NEAR(points.back().x(), 0.9, 1e-12);
  EXPECT_NEAR(points.back().y(), 0.45, 1e-12);
  EXPECT_NEAR(points.back().z(), 3.6, 1e-12);
}

TEST(Vcre, ZeroForAPerfectPrediction) {
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
  EXPECT_NEAR(Vcre({R, {0.1, 0.2, 0.3}}, {R, {0.1, 0.2, 0.3}}, K()), 0.0, 1e-9);
}

TEST(Vcre, KnownTranslationOffset) {
  // GT identity, prediction t = (0.1, 0, 0): M = T_est^-1 T_gt shifts points by -0.1 m in x,
  // moving u by 400 * 0.1 / z. 28 points per depth z_k = 1.8 + 0.3 k, so
  // VCRE = 40 * mean_k 1 / z_k.
  double mean_inv_z = 0;
  for (int k = 0; k < 7; ++k) mean_inv_z += 1.0 / (1.8 + 0.3 * k) / 7;
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  EXPECT_NEAR(Vcre({kI, {0.1, 0, 0}}, {kI, zero}, K()), 40 * mean_inv_z, 1e-9);
  // Symmetric grid in x: the benchmark residual (+0.1 m shift) gives the same value here.
  const VcreResidual benchmark = VcreResidual::kBenchmark;
  EXPECT_NEAR(Vcre({kI, {0.1, 0, 0}}, {kI, zero}, K(), benchmark), 40 * mean_inv_z, 1e-9);
}

TEST(Vcre, ResidualFormsDifferWithRotationAndTranslation) {
  // T_est = I, T_gt = (Rz(20 deg), t): SRPose moves X by T_gt, the benchmark by T_gt^-1.
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(20 * kPi / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Vector3d t(0.2, 0, 0);
  const VcreResidual benchmark = VcreResidual::kBenchmark;
  const double a = Vcre({kI, Eigen::Vector3d::Zero()}, {R, t}, K());
  const double b = Vcre({kI, Eigen::Vector3d::Zero()}, {R, t}, K(), benchmark);
  EXPECT_GT(std::abs(a - b), 1.0);
  // SRPose with (est = T, gt = I) moves X by T^-1, as the benchmark with (est = I, gt = T);
  // SRPose with (est = T^-1, gt = I) moves X by T, as SRPose with (est = I, gt = T).
  const Eigen::Matrix3d Rt = R.transpose();
  EXPECT_NEAR(Vcre({R, t}, {kI, Eigen::Vector3d::Zero()}, K()), b, 1e-9);
  EXPECT_NEAR(Vcre({Rt, -Rt * t}, {kI, Eigen::Vector3d::Zero()}, K()), a, 1e-9);
}

TEST(Vcre, ClampAndNanRotation) {
  // t_est = (100, 0, 0): every shifted point projects far left and is clamped to u = 0, v
  // unchanged, so VCRE = mean u_gt = 270 (u_gt = 400 x / z + 270, x symmetric about 0).
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  EXPECT_NEAR(Vcre({kI, {100, 0, 0}}, {kI, zero}, K()), 270.0, 1e-9);
  // A NaN rotation is replaced by T_est = I (its translation ignored too).
  const Eigen::Matrix3d nan = Eigen::Matrix3d::Constant(NAN);
  const Eigen::Vector3d t_gt(0.05, 0.02, 0.1);
  EXPECT_NEAR(Vcre({nan, {5, 5, 5}}, {kI, t_gt}, K()), Vcre({kI, zero}, {kI, t_gt}, K()), 1e-12);
  geometry::Camera bad = K();
  bad.width = 0;
  EXPECT_THROW(Vcre({kI, zero}, {kI, zero}, bad), Error);
}

TEST(MapFree, CameraCentreAndQuaternionErrors) {
  // Est (Rz(90), t = (1, 0, 0)): c = -R^T t = -Rz(-90) e_x = (0, 1, 0); GT identity, c = 0.
  const Eigen::Matrix3d Rz90 =
      Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const MapFreeError e = MapFreePoseError({Rz90, {1, 0, 0}}, {kI, Eigen::Vector3d::Zero()});
  EXPECT_NEAR(e.t_m, 1.0, 1e-12);
  EXPECT_NEAR(e.rot_deg, 90.0, 1e-9);
  // 170 deg stays 170 (quaternion double cover handled by |sin|).
  const Eigen::Matrix3d R170 =
      Eigen::AngleAxisd(170 * kPi / 180, Eigen::Vector3d::UnitX()).toRotationMatrix();
  EXPECT_NEAR(MapFreePoseError({R170, {0, 0, 0}}, {kI, {0, 0, 0}}).rot_deg, 170.0, 1e-6);
}

TEST(MapFree, PrecisionThresholdsAreStrictAndCountMissingQueries) {
  // Of 5 expected queries: (0.1, 4) and (0.24999, 4.9999) pass; (0.3, 1) fails on t,
  // (0.1, 6) on rotation, (0.25, 1) on the strict t bound; the fifth query is missing.
  const std::vector<MapFreeError> errors = {
      {0.1, 4}, {0.3, 1}, {0.1, 6}, {0.24999, 4.9999}, {0.25, 1}};
  EXPECT_DOUBLE_EQ(MapFreePosePrecision(errors, 6), 2.0 / 6);
  EXPECT_DOUBLE_EQ(VcrePrecision({10, 89.9, 90, 200}, 5), 2.0 / 5);
  EXPECT_THROW(VcrePrecision({1, 2}, 1), Error);
}

}  // namespace
}  // namespace srpose::metrics
