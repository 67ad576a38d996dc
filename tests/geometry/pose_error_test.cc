#include "srpose/geometry/pose_error.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "srpose/core/error.h"

namespace srpose::geometry {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Matrix3d Rz(double deg) {
  return Eigen::AngleAxisd(deg * kPi / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

// float32(0.99999): 1e-5 / 2^-24 = 167.77 ulps below 1, rounded to 168, so the clip bound
// is 1 - 168 * 2^-24 and the floor is its arccos in degrees (0.256409 deg; the float64
// bound 0.99999 would give 0.256235 deg).
double FloorA() { return std::acos(1.0 - 168.0 * std::ldexp(1.0, -24)) * 180.0 / kPi; }

TEST(PoseErrorA, IdenticalPosesHitTheFloat32ClipFloor) {
  const Eigen::Vector3d t(0.3, -0.1, 1.0);
  const PoseError e = PoseErrorA({Rz(20), t}, {Rz(20), t});
  EXPECT_NEAR(e.rot_deg, FloorA(), 2e-5);
  EXPECT_NEAR(e.t_deg, FloorA(), 2e-5);
  EXPECT_GT(e.rot_deg, 0.2563);  // not the float64 value 0.25623
  EXPECT_NEAR(e.pose_deg(), FloorA(), 2e-5);
}

TEST(PoseErrorA, KnownRotationAndTranslationAngles) {
  // tr(Rz(a)^T Rz(b)) = 1 + 2 cos(b - a): 30 degrees apart.
  const Eigen::Vector3d x(1, 0, 0), y(0, 1, 0);
  const PoseError e = PoseErrorA({Rz(10), x}, {Rz(40), Rz(60) * x});
  EXPECT_NEAR(e.rot_deg, 30.0, 1e-4);
  EXPECT_NEAR(e.t_deg, 60.0, 1e-4);
  EXPECT_NEAR(e.pose_deg(), 60.0, 1e-4);
  // 120 degrees between the directions folds to 180 - 120 = 60.
  EXPECT_NEAR(PoseErrorA({Rz(0), x}, {Rz(0), Rz(120) * x}).t_deg, 60.0, 1e-4);
  // Orthogonal directions: 90, the largest folded value.
  EXPECT_NEAR(PoseErrorA({Rz(0), x}, {Rz(0), y}).t_deg, 90.0, 1e-4);
}

TEST(PoseErrorA, OppositeTranslationFoldsToTheFloor) {
  // e_t = acos(-0.99999f) = 180 - floor before the fold, min(e, 180 - e) = floor after.
  const Eigen::Vector3d t(0, 0, 2);
  EXPECT_NEAR(TranslationAngleA(-t, t), 180.0 - FloorA(), 2e-4);
  EXPECT_NEAR(PoseErrorA({Rz(0), -t}, {Rz(0), t}).t_deg, FloorA(), 2e-4);
  // Rotation by 180 degrees: capped at 180 - floor.
  EXPECT_NEAR(RotationErrorA(Rz(0), Rz(180)), 180.0 - FloorA(), 2e-4);
}

TEST(PoseErrorB, Float64ClipToOneAndTheAmbiguityFold) {
  const Eigen::Vector3d t(0.2, 0.5, -1);
  const PoseError same = PoseErrorB({Rz(5), t}, {Rz(5), t});
  EXPECT_NEAR(same.rot_deg, 0.0, 1e-5);  // acos(1 - rounding) ~ 1e-6 deg
  EXPECT_NEAR(same.t_deg, 0.0, 1e-5);
  const PoseError flipped = PoseErrorB({Rz(0), -t}, {Rz(25), t});
  EXPECT_NEAR(flipped.t_deg, 0.0, 1e-5);  // 180 folds to 0
  EXPECT_NEAR(flipped.rot_deg, 25.0, 1e-9);
  EXPECT_NEAR(FoldTranslationAmbiguity(135.0), 45.0, 1e-12);
  EXPECT_NEAR(FoldTranslationAmbiguity(30.0), 30.0, 1e-12);
}

TEST(PoseErrorB, NanPredictionsScore180ForBaselinesOnly) {
  const Eigen::Matrix3d nan = Eigen::Matrix3d::Constant(NAN);
  const Eigen::Vector3d t(1, 0, 0);
  const PoseError baseline = PoseErrorB({nan, t}, {Rz(0), t}, /*nan_is_180=*/true);
  EXPECT_EQ(baseline.rot_deg, 180.0);
  EXPECT_EQ(baseline.t_deg, 180.0);
  const PoseError model = PoseErrorB({nan, t}, {Rz(0), t}, /*nan_is_180=*/false);
  EXPECT_TRUE(std::isnan(model.rot_deg));
  EXPECT_TRUE(std::isnan(model.pose_deg()));
  // A zero translation on the numpy path is 0/0: NaN unless it counts as a failure.
  EXPECT_TRUE(std::isnan(PoseErrorB({Rz(0), Eigen::Vector3d::Zero()}, {Rz(0), t}).t_deg));
}

TEST(PoseError, PathsAgreeAwayFromTheClipAndParse) {
  const Eigen::Vector3d t(1, 2, 3), u(-1, 2, 2.5);
  const PoseError a = ComputePoseError(ErrorPath::kLightning, {Rz(3), t}, {Rz(47), u});
  const PoseError b = ComputePoseError(ErrorPath::kNumpy, {Rz(3), t}, {Rz(47), u});
  EXPECT_NEAR(a.rot_deg, b.rot_deg, 1e-3);
  EXPECT_NEAR(a.t_deg, b.t_deg, 1e-3);
  EXPECT_EQ(ParseErrorPath("a"), ErrorPath::kLightning);
  EXPECT_EQ(ParseErrorPath("b"), ErrorPath::kNumpy);
  EXPECT_STREQ(ErrorPathName(ErrorPath::kNumpy), "b");
  EXPECT_THROW(ParseErrorPath("c"), Error);
  EXPECT_DOUBLE_EQ(TranslationDistance({Rz(0), {1, 2, 3}}, {Rz(90), {1, 2, 1}}), 2.0);
  EXPECT_TRUE(IsFinite({Rz(10), t}));
  EXPECT_FALSE(IsFinite({Rz(10), Eigen::Vector3d::Constant(NAN)}));
}

}  // namespace
}  // namespace srpose::geometry
