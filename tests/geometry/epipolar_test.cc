// F of a relative pose: the projections of one 3-D point satisfy x1^T F x0 = 0, and
// Skew is the cross product.
#include "srpose/geometry/epipolar.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "srpose/geometry/camera.h"
#include "testing/testing.h"

namespace srpose::geometry {
namespace {

TEST(FundamentalMatrix, ProjectionsOfOnePointSatisfyTheEpipolarConstraint) {
  std::mt19937_64 rng(testing::TestSeed());
  std::uniform_real_distribution<double> u(-1, 1);
  const Eigen::Matrix3d K0 = MakeK(500, 510, 320, 240), K1 = MakeK(450, 455, 300, 250);
  Pose T_0to1;
  T_0to1.R =
      Eigen::AngleAxisd(0.23, Eigen::Vector3d(0.1, -0.2, 0.05).normalized()).toRotationMatrix();
  T_0to1.t = {0.3, -0.1, 0.05};
  const Eigen::Matrix3d F = FundamentalMatrix(T_0to1, K0, K1);
  for (int i = 0; i < 20; ++i) {
    const Eigen::Vector3d X0(u(rng), u(rng), 3 + u(rng));
    const Eigen::Vector3d x0 = K0 * X0.hnormalized().homogeneous();
    const Eigen::Vector3d x1 = K1 * T_0to1(X0).hnormalized().homogeneous();
    const Eigen::Vector3d line1 = F * x0;
    // Distance in pixels from x1 to the epipolar line of x0.
    EXPECT_LT(std::abs(x1.dot(line1)) / std::hypot(line1[0], line1[1]), 1e-9);
  }
  const Eigen::Vector3d a(1, 2, 3), b(-2, 0.5, 4);
  EXPECT_LT((Skew(a) * b - a.cross(b)).norm(), 1e-12);
}

}  // namespace
}  // namespace srpose::geometry
