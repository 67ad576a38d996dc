// The pose type, its convention (x_b = R x_a + t) and the rotation conversions: known values,
// round trips and invariants.
#include "srpose/geometry/pose.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <Eigen/Geometry>
#include <cmath>
#include <functional>
#include <random>

#include "srpose/core/error.h"
#include "srpose/geometry/camera.h"
#include "srpose/geometry/epipolar.h"
#include "srpose/geometry/rotation.h"
#include "testing/testing.h"

namespace srpose::geometry {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Matrix3d Rz(double deg) {
  return Eigen::AngleAxisd(deg * kPi / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

Pose RandomPose(std::mt19937_64* rng) {
  std::normal_distribution<double> n(0, 1);
  const Eigen::Vector4d q(n(*rng), n(*rng), n(*rng), n(*rng));
  return {QuaternionToMatrix(q[0], q[1], q[2], q[3]), Eigen::Vector3d(n(*rng), n(*rng), n(*rng))};
}

torch::Tensor AsTensor(const Eigen::Matrix3d& m) {
  auto t = torch::empty({1, 3, 3}, torch::kFloat64);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) t[0][r][c] = m(r, c);
  }
  return t;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Pose, MapsPointsAsWrittenInTheConvention) {
  const Pose cam1_from_cam0{Rz(90), Eigen::Vector3d(1, 2, 3)};
  // x1 = R x0 + t: Rz(90) takes (1, 0, 0) to (0, 1, 0).
  EXPECT_TRUE(cam1_from_cam0(Eigen::Vector3d(1, 0, 0)).isApprox(Eigen::Vector3d(1, 3, 3)));
}

TEST(Pose, InverseAndCompositionAreConsistent) {
  std::mt19937_64 rng(testing::TestSeed());
  for (int i = 0; i < 20; ++i) {
    const Pose a = RandomPose(&rng), b = RandomPose(&rng), c = RandomPose(&rng);
    const Eigen::Vector3d x(0.3, -1.2, 2.5);
    EXPECT_TRUE((a * a.Inverse())(x).isApprox(x, 1e-12));
    EXPECT_TRUE((a * b)(x).isApprox(a(b(x)), 1e-12));
    EXPECT_TRUE(((a * b) * c).Matrix().isApprox((a * (b * c)).Matrix(), 1e-12));
    EXPECT_TRUE(PoseFromMatrix(a.Matrix()).Matrix().isApprox(a.Matrix()));
    EXPECT_TRUE(a.Inverse().Matrix().isApprox(a.Matrix().inverse(), 1e-12));
  }
}

TEST(Pose, RelativePoseTakesCamera0PointsToCamera1) {
  std::mt19937_64 rng(testing::TestSeed());
  const Pose cam0_from_world = RandomPose(&rng), cam1_from_world = RandomPose(&rng);
  const Pose T_0to1 = RelativePose(cam0_from_world, cam1_from_world);
  const Eigen::Vector3d X(1.5, -0.5, 4.0);
  EXPECT_TRUE(T_0to1(cam0_from_world(X)).isApprox(cam1_from_world(X), 1e-12));
  EXPECT_TRUE(RelativePose(cam0_from_world, cam0_from_world).Matrix().isIdentity(1e-12));
}

TEST(Pose, CheckRefusesNonFiniteAndNonRotations) {
  Pose p;
  EXPECT_EQ(ErrorOf([&] { CheckPose(p, "pose.txt"); }), "");
  p.t.x() = NAN;
  EXPECT_EQ(ErrorOf([&] { CheckPose(p, "pose.txt"); }), "pose.txt: pose is not finite");
  p.t.x() = 0;
  p.R(0, 0) = -1;  // a reflection: orthonormal, det -1
  EXPECT_NE(
      ErrorOf([&] { CheckPose(p, "pose.txt"); }).find("pose.txt: not a rotation matrix (det -1"),
      std::string::npos);
  p.R = 2 * Eigen::Matrix3d::Identity();
  EXPECT_NE(ErrorOf([&] { CheckPose(p, "pose.txt"); }).find("max |R^T R - I| 3"),
            std::string::npos);
}

TEST(Rotation, QuaternionKnownValuesAndRoundTrip) {
  const double h = std::sqrt(0.5);
  EXPECT_TRUE(QuaternionToMatrix(h, 0, 0, h).isApprox(Rz(90), 1e-12));
  EXPECT_TRUE(QuaternionToMatrix(2 * h, 0, 0, 2 * h).isApprox(Rz(90), 1e-12));  // normalised
  EXPECT_TRUE(QuaternionToMatrix(0, 0, 0, 0).isIdentity());
  EXPECT_TRUE(MatrixToQuaternion(Rz(90)).isApprox(Eigen::Vector4d(h, 0, 0, h), 1e-12));
  // 270 degrees about z is -90: w would be negative, the sign is flipped.
  EXPECT_TRUE(MatrixToQuaternion(Rz(270)).isApprox(Eigen::Vector4d(h, 0, 0, -h), 1e-12));
  std::mt19937_64 rng(testing::TestSeed());
  for (int i = 0; i < 20; ++i) {
    const Eigen::Matrix3d R = RandomPose(&rng).R;
    const Eigen::Vector4d q = MatrixToQuaternion(R);
    EXPECT_GE(q[0], 0);
    EXPECT_NEAR(q.norm(), 1, 1e-12);
    EXPECT_TRUE(QuaternionToMatrix(q[0], q[1], q[2], q[3]).isApprox(R, 1e-12));
  }
}

TEST(Rotation, AxisAngleKnownValuesAndRoundTrip) {
  EXPECT_TRUE(AxisAngleToMatrix(Eigen::Vector3d(0, 0, kPi / 2)).isApprox(Rz(90), 1e-12));
  EXPECT_TRUE(AxisAngleToMatrix(Eigen::Vector3d::Zero()).isIdentity());
  EXPECT_TRUE(MatrixToAxisAngle(Eigen::Matrix3d::Identity()).isZero());
  const Eigen::Vector3d rvec(0.3, -0.2, 0.9);
  EXPECT_TRUE(MatrixToAxisAngle(AxisAngleToMatrix(rvec)).isApprox(rvec, 1e-12));
}

TEST(Rotation, AnglesBetweenRotations) {
  EXPECT_NEAR(RotationAngleDeg(Rz(30), Rz(75)), 45, 1e-9);
  EXPECT_NEAR(RotationAngleDeg(Rz(-120)), 120, 1e-9);
  EXPECT_NEAR(RotationAngleDeg(Rz(180)), 180, 1e-6);
  EXPECT_EQ(RotationAngleDeg(Eigen::Matrix3d::Identity()), 0);
  // The batched torch angle agrees (radians, clip 1 for the exact value).
  EXPECT_NEAR(RotationAngle(AsTensor(Rz(30)), AsTensor(Rz(75)), 1.0).item<double>(), 45 * kPi / 180,
              1e-9);
}

TEST(Rotation, SixDRepresentationGivesRotations) {
  auto identity = RotationAngle(
      Rotation6dToMatrix(torch::tensor({{1.0, 0.0, 0.0, 0.0, 1.0, 0.0}}, torch::kFloat64)),
      torch::eye(3, torch::kFloat64).unsqueeze(0), 1.0);
  EXPECT_NEAR(identity.item<double>(), 0, 1e-6);
  // Columns x = a/|a|: a = (2, 0, 0) and b = (1, 1, 0) give the identity as well.
  const auto R =
      Rotation6dToMatrix(torch::tensor({{2.0, 0.0, 0.0, 1.0, 1.0, 0.0}}, torch::kFloat64));
  EXPECT_LT(testing::MaxAbsDiff(R[0], torch::eye(3, torch::kFloat64)), 1e-12);
  const auto Rs = Rotation6dToMatrix(torch::randn({16, 6}, torch::kFloat64));
  const auto RtR = torch::matmul(Rs.transpose(1, 2), Rs);
  EXPECT_LT(testing::MaxAbsDiff(RtR, torch::eye(3, torch::kFloat64).expand({16, 3, 3})), 1e-12);
  EXPECT_LT((torch::linalg_det(Rs) - 1).abs().max().item<double>(), 1e-12);
}

TEST(Rotation, IsRotation) {
  EXPECT_TRUE(IsRotation(Rz(33)));
  Eigen::Matrix3d reflection = Eigen::Matrix3d::Identity();
  reflection(2, 2) = -1;
  EXPECT_FALSE(IsRotation(reflection));
  EXPECT_FALSE(IsRotation(1.01 * Rz(10)));
  EXPECT_TRUE(IsRotation(1.0001 * Rz(10)));  // within the default 1e-3
  EXPECT_FALSE(IsRotation(Eigen::Matrix3d::Constant(NAN)));
}

TEST(Camera, IntrinsicsChecksNameTheSourceAndTheValues) {
  EXPECT_EQ(ErrorOf([] { CheckIntrinsics(MakeK(500, 510, 320, 240), "K0"); }), "");
  EXPECT_EQ(MakeK(500, 510, 320, 240)(1, 1), 510);
  EXPECT_NE(ErrorOf([] {
              CheckIntrinsics(MakeK(NAN, 510, 320, 240), "K0");
            }).find("K0 contains NaN or infinite values (fx nan"),
            std::string::npos);
  Eigen::Matrix3d K = MakeK(500, 510, 320, 240);
  K(2, 2) = 2;
  EXPECT_NE(ErrorOf([&] {
              CheckIntrinsics(K, "cam.txt");
            }).find("cam.txt: last row must be (0, 0, 1), got (0, 0, 2)"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] {
              CheckIntrinsics(MakeK(0, 510, 320, 240), "K1");
            }).find("K1 is singular or not an intrinsic matrix"),
            std::string::npos);
}

TEST(Epipolar, KnownValuesAndTheEpipolarConstraint) {
  const Eigen::Vector3d v(1, -2, 3), w(0.5, 4, -1);
  EXPECT_TRUE((Skew(v) * w).isApprox(v.cross(w)));
  Eigen::Matrix3d E_want;
  E_want << 0, 0, 0, 0, 0, -1, 0, 1, 0;
  EXPECT_TRUE(
      EssentialMatrix({Eigen::Matrix3d::Identity(), Eigen::Vector3d(1, 0, 0)}).isApprox(E_want));
  std::mt19937_64 rng(testing::TestSeed());
  const Pose T_0to1 = RandomPose(&rng);
  const Eigen::Matrix3d K0 = MakeK(500, 520, 320, 240), K1 = MakeK(610, 600, 300, 250);
  const Eigen::Matrix3d F = FundamentalMatrix(T_0to1, K0, K1);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 10; ++i) {
    const Eigen::Vector3d X0(u(rng), u(rng), 3 + u(rng));
    const Eigen::Vector3d x0 = K0 * X0, x1 = K1 * T_0to1(X0);
    EXPECT_NEAR((x1 / x1.z()).dot(F * (x0 / x0.z())) / F.norm(), 0, 1e-12);
  }
}

// The target lies on the optical axis in front of the camera, which sits at `center`;
// without roll image x is horizontal and image y points down; roll turns both about the
// axis.
TEST(Pose, LookAtPutsTheTargetOnTheOpticalAxis) {
  const Eigen::Vector3d center(1, -2, 1.5), target(4, 2, 0.5);
  const Pose level = LookAt(center, target, 0);
  EXPECT_TRUE(IsRotation(level.R));
  EXPECT_LT(level(center).norm(), 1e-12);
  const Eigen::Vector3d t = level(target);
  EXPECT_NEAR(t.x(), 0, 1e-12);
  EXPECT_NEAR(t.y(), 0, 1e-12);
  EXPECT_NEAR(t.z(), (target - center).norm(), 1e-12);
  const Eigen::Matrix3d world_from_cam = level.R.transpose();
  EXPECT_NEAR(world_from_cam.col(0).z(), 0, 1e-12);  // image x is horizontal
  EXPECT_LT(world_from_cam.col(1).z(), 0);           // image y points down
  const double roll = 0.3;
  const Pose rolled = LookAt(center, target, roll);
  EXPECT_TRUE(rolled(target).isApprox(t, 1e-12));
  EXPECT_NEAR(std::acos(rolled.R.row(0).dot(level.R.row(0))), roll, 1e-9);
  EXPECT_TRUE((rolled.R * level.R.transpose())
                  .isApprox(Eigen::AngleAxisd(-roll, Eigen::Vector3d::UnitZ()).matrix(), 1e-12));
}

}  // namespace
}  // namespace srpose::geometry
