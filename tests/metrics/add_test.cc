#include "srpose/metrics/add.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "srpose/core/error.h"
#include "testing/testing.h"

namespace srpose::metrics {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Matrix3d Rot(double deg, const Eigen::Vector3d& axis) {
  return Eigen::AngleAxisd(deg * kPi / 180, axis.normalized()).toRotationMatrix();
}

// 8 points on a circle of radius 0.1 m in the z = 0 plane: symmetric under Rz(45 deg).
Points3 Ring() {
  Points3 ring;
  for (int i = 0; i < 8; ++i) {
    ring.emplace_back(0.1 * std::cos(i * kPi / 4), 0.1 * std::sin(i * kPi / 4), 0.0);
  }
  return ring;
}

TEST(Add, TranslationOffsetMovesEveryPointEqually) {
  const Eigen::Matrix3d R = Rot(30, {1, 2, 3});
  const Eigen::Vector3d t(0.1, 0.2, 0.5), offset(0.01, 0, 0);
  // (R p + t + offset) - (R p + t) = offset for every p: ADD = ADD-S = |offset| = 0.01
  // (ADD-S: the ring's nearest neighbour spacing 0.0765 m exceeds the offset).
  EXPECT_NEAR(Add(Ring(), {R, t + offset}, {R, t}), 0.01, 1e-12);
  EXPECT_NEAR(AddS(Ring(), {R, t + offset}, {R, t}), 0.01, 1e-12);
}

TEST(Add, RotationAppliedInObjectModelCoordinates) {
  // (Rz(90) - I) p has length sqrt(2) |p_xy|: points e_x, e_y, e_z (scaled 0.1) give
  // (0.1 sqrt2 + 0.1 sqrt2 + 0) / 3.
  const Points3 axes = {{0.1, 0, 0}, {0, 0.1, 0}, {0, 0, 0.1}};
  const Eigen::Vector3d t(0, 0, 1);
  EXPECT_NEAR(Add(axes, {Rot(90, {0, 0, 1}), t}, {Eigen::Matrix3d::Identity(), t}),
              0.2 * std::sqrt(2.0) / 3, 1e-12);
  // The quirk: a model point at the object origin does not move under any rotation, even
  // though the object sits 1 m in front of camera 0 (textbook ADD would be sqrt(2) m).
  EXPECT_NEAR(Add({{0, 0, 0}}, {Rot(90, {1, 0, 0}), t}, {Eigen::Matrix3d::Identity(), t}), 0.0,
              1e-12);
}

TEST(AddS, SymmetricObjectHasZeroAddS) {
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  const Eigen::Vector3d t(0.05, 0, 0.8);
  // Rz(45) maps the ring onto itself: ADD-S = 0, while ADD is the chord 2 r sin(22.5 deg).
  EXPECT_NEAR(AddS(Ring(), {Rot(45, {0, 0, 1}), t}, {I, t}), 0.0, 1e-12);
  EXPECT_NEAR(Add(Ring(), {Rot(45, {0, 0, 1}), t}, {I, t}), 0.2 * std::sin(kPi / 8), 1e-12);
  // Rz(22.5) puts every predicted point midway: nearest distance = chord 2 r sin(11.25 deg).
  EXPECT_NEAR(AddS(Ring(), {Rot(22.5, {0, 0, 1}), t}, {I, t}), 0.2 * std::sin(kPi / 16), 1e-12);
}

TEST(AddS, KdTreeMatchesBruteForce) {
  std::mt19937_64 rng(testing::TestSeed());
  std::normal_distribution<double> normal(0.0, 0.05);
  Points3 cloud(2000);
  for (auto& p : cloud) p = Eigen::Vector3d(normal(rng), normal(rng), 2 * normal(rng));
  const KdTree3 tree(cloud);
  for (int q = 0; q < 200; ++q) {
    const Eigen::Vector3d query(normal(rng), normal(rng), normal(rng));
    double best = INFINITY;
    for (const auto& p : cloud) best = std::min(best, (p - query).squaredNorm());
    double found = 0;
    const int i = tree.Nearest(query, &found);
    ASSERT_GE(i, 0);
    EXPECT_DOUBLE_EQ(found, best);
    EXPECT_DOUBLE_EQ((cloud[i] - query).squaredNorm(), best);
  }
  EXPECT_EQ(KdTree3({}).Nearest({0, 0, 0}), -1);
}

TEST(AddS, NanPoseAndEmptyModel) {
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  const Eigen::Vector3d t(0, 0, 1);
  EXPECT_TRUE(std::isnan(AddS(Ring(), {Eigen::Matrix3d::Constant(NAN), t}, {I, t})));
  EXPECT_TRUE(std::isnan(Add(Ring(), {Eigen::Matrix3d::Constant(NAN), t}, {I, t})));
  EXPECT_THROW(Add({}, {I, t}, {I, t}), Error);
  EXPECT_THROW(AddS({}, {I, t}, {I, t}), Error);
}

}  // namespace
}  // namespace srpose::metrics
