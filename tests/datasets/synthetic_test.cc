// The synthetic renderer: geometry of the rendered depth against T_0to1, determinism,
// camera sampling, keypoint richness, object boxes and the map-free layout.
#include "srpose/datasets/synthetic/synthetic.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cstdlib>
#include <opencv2/core/utility.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "testing/testing.h"

namespace srpose {
namespace {

SyntheticOptions Small(const std::string& task) {
  SyntheticOptions o;
  o.task = task;
  o.train_pairs = 40;
  o.val_pairs = 40;
  o.test_pairs = 40;
  o.pairs_per_scene = 4;
  o.texture_bank = 12;
  return o;
}

double AngleDeg(const Eigen::Matrix3d& R) {
  return std::acos(std::clamp((R.trace() - 1) / 2, -1.0, 1.0)) * 180 / M_PI;
}

// Reprojection of view-0 pixels (stride 5) into view 1 through their depth and T_0to1.
struct Reprojection {
  int samples = 0;          // pixels of view 0 with depth (and the requested mask value)
  int in_view = 0;          // ... landing inside view 1 in front of the camera
  int consistent = 0;       // ... where view 1 sees the same depth
  int behind = 0;           // ... where view 1 sees something farther: geometry error
  int on_object = 0;        // consistent ones landing on the object mask of view 1
  double colour_error = 0;  // mean |grey0 - grey1| over the consistent ones
};

Reprojection Reproject(const SyntheticPair& pair, const Eigen::Matrix3d& R,
                       const Eigen::Vector3d& t, int mask_value) {
  const PairView& v0 = pair.sample.view0;
  const PairView& v1 = pair.sample.view1;
  cv::Mat grey0, grey1;
  cv::cvtColor(v0.image, grey0, cv::COLOR_BGR2GRAY);
  cv::cvtColor(v1.image, grey1, cv::COLOR_BGR2GRAY);
  const Eigen::Matrix3d K0_inv = v0.camera.K.inverse();
  Reprojection r;
  for (int y = 0; y < v0.camera.height; y += 5) {
    for (int x = 0; x < v0.camera.width; x += 5) {
      const float d0 = v0.depth.at<float>(y, x);
      if (d0 <= 0 || pair.object_mask0.at<uchar>(y, x) != mask_value) continue;
      ++r.samples;
      const Eigen::Vector3d X1 = R * (d0 * K0_inv * Eigen::Vector3d(x, y, 1)) + t;
      if (X1.z() < 0.05) continue;
      const Eigen::Vector3d p = v1.camera.K * X1 / X1.z();
      const int u = static_cast<int>(std::lround(p.x())), v = static_cast<int>(std::lround(p.y()));
      if (u < 0 || v < 0 || u >= v1.camera.width || v >= v1.camera.height) continue;
      ++r.in_view;
      const double d1 = v1.depth.at<float>(v, u);
      const double tol = 0.01 * X1.z() + 0.01;
      // A geometry error: even the nearest of the 3x3 neighbours is behind the point
      // (one pixel of slack for the rounding at silhouettes).
      double nearest = 1e9;
      for (int dv = -1; dv <= 1; ++dv)
        for (int du = -1; du <= 1; ++du) {
          const int uu = std::clamp(u + du, 0, v1.camera.width - 1),
                    vv = std::clamp(v + dv, 0, v1.camera.height - 1);
          nearest = std::min(nearest, static_cast<double>(v1.depth.at<float>(vv, uu)));
        }
      if (nearest > X1.z() + tol) ++r.behind;
      if (std::fabs(d1 - X1.z()) > tol) continue;
      ++r.consistent;
      r.on_object += pair.object_mask1.at<uchar>(v, u) != 0;
      r.colour_error += std::abs(grey0.at<uchar>(y, x) - grey1.at<uchar>(v, u));
    }
  }
  if (r.consistent > 0) r.colour_error /= r.consistent;
  return r;
}

TEST(SyntheticScene, DepthReprojectsThroughT0to1) {
  SyntheticOptions o = Small("scene");
  o.exposure_jitter = 0;
  SyntheticDataset data(o, "test");
  for (size_t i : {0, 5, 11}) {
    const SyntheticPair pair = data.Render(i);
    const PairSample& s = pair.sample;
    const Reprojection r = Reproject(pair, s.T_0to1.R, s.T_0to1.t, 0);
    SCOPED_TRACE(s.id);
    ASSERT_GT(r.samples, 10000);
    EXPECT_GT(r.in_view, r.samples / 5) << "too little overlap";
    EXPECT_GT(r.consistent, r.in_view / 2);
    EXPECT_LT(r.behind, r.in_view / 50 + 5);
    EXPECT_LT(r.colour_error, 20);
    // The inverse pose must fail the same check (the check has power).
    const Reprojection wrong =
        Reproject(pair, s.T_0to1.R.transpose(), -s.T_0to1.R.transpose() * s.T_0to1.t, 0);
    EXPECT_LT(wrong.consistent, wrong.in_view / 3 + 1);
  }
}

TEST(SyntheticObject, ObjectPixelsMoveWithTheObject) {
  SyntheticOptions o = Small("object");
  o.exposure_jitter = 0;
  SyntheticDataset data(o, "test");
  for (size_t i : {0, 6, 13}) {
    const SyntheticPair pair = data.Render(i);
    const PairSample& s = pair.sample;
    SCOPED_TRACE(s.id);
    const Reprojection object = Reproject(pair, s.T_0to1.R, s.T_0to1.t, 1);
    ASSERT_GT(object.samples, 50) << "object too small in view 0";
    EXPECT_EQ(object.in_view, object.samples);  // the object stays inside the image
    EXPECT_GT(object.consistent, object.samples / 3);
    EXPECT_LT(object.behind, object.samples / 20 + 3);
    EXPECT_GT(object.on_object, 0.97 * object.consistent);
    EXPECT_LT(object.colour_error, 25);
    // The background is static: identity maps it onto itself where the object is absent.
    const Reprojection background =
        Reproject(pair, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), 0);
    EXPECT_GT(background.consistent, 0.8 * background.samples);
    EXPECT_EQ(s.view0.camera.K, s.view1.camera.K);  // one fixed camera
  }
}

TEST(SyntheticDataset, SameSeedAndIndexGiveIdenticalPairs) {
  for (const char* task : {"scene", "object", "mapfree"}) {
    SCOPED_TRACE(task);
    SyntheticOptions o = Small(task);
    o.texture_bank = 4;
    SyntheticDataset a(o, "train"), b(o, "train"), val(o, "val");
    SyntheticOptions other_seed = o;
    other_seed.seed = 7;
    SyntheticDataset c(other_seed, "train");
    const PairSample x = a.Get(9), y = b.Get(9);
    EXPECT_EQ(cv::norm(x.view0.image, y.view0.image, cv::NORM_INF), 0);
    EXPECT_EQ(cv::norm(x.view1.image, y.view1.image, cv::NORM_INF), 0);
    EXPECT_EQ(cv::norm(x.view1.depth, y.view1.depth, cv::NORM_INF), 0);
    EXPECT_EQ(x.T_0to1.R, y.T_0to1.R);
    EXPECT_EQ(x.T_0to1.t, y.T_0to1.t);
    EXPECT_EQ(x.id, y.id);
    for (const PairSample& z : {val.Get(9), c.Get(9)}) {
      EXPECT_GT((z.T_0to1.t - x.T_0to1.t).norm(), 1e-6);
      const bool same_size = z.view0.image.size() == x.view0.image.size();
      EXPECT_TRUE(!same_size || cv::norm(z.view0.image, x.view0.image, cv::NORM_L1) > 0);
    }
  }
}

TEST(SyntheticDataset, ConcurrentRendersMatchSerialOnes) {
  const SyntheticOptions o = Small("scene");
  SyntheticDataset data(o, "train");
  PairSample threaded[2];
  std::thread t0([&] { threaded[0] = data.Get(3); });
  std::thread t1([&] { threaded[1] = data.Get(17); });
  t0.join();
  t1.join();
  EXPECT_EQ(cv::norm(threaded[0].view1.image, data.Get(3).view1.image, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(threaded[1].view0.image, data.Get(17).view0.image, cv::NORM_INF), 0);
}

// The texture bank is resized and normalised by OpenCV, which splits rows across its
// threads: the pixels must not depend on how many.
TEST(SyntheticDataset, RendersDoNotDependOnOpenCvThreads) {
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  const PairSample one = SyntheticDataset(Small("scene"), "test").Get(5);
  cv::setNumThreads(2);
  const PairSample two = SyntheticDataset(Small("scene"), "test").Get(5);
  cv::setNumThreads(threads);
  EXPECT_EQ(cv::norm(one.view0.image, two.view0.image, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(one.view1.image, two.view1.image, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(one.view1.depth, two.view1.depth, cv::NORM_INF), 0);
}

TEST(SyntheticScene, CamerasDifferAndPosesRespectTheLimits) {
  SyntheticOptions o = Small("scene");
  o.max_rotation_deg = 25;
  o.max_translation_m = 1.5;
  SyntheticDataset data(o, "val");
  int different_sizes = 0;
  double largest_angle = 0;
  for (size_t i = 0; i < 12; ++i) {
    const PairSample s = data.Get(i);
    SCOPED_TRACE(s.id);
    const Eigen::Matrix3d& R = s.T_0to1.R;
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-9);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-9);
    const double angle = AngleDeg(R);
    largest_angle = std::max(largest_angle, angle);
    EXPECT_LE(angle, 25.0 + 1e-6);
    EXPECT_LE(s.T_0to1.t.norm(), 1.5 + 1e-9);  // |t_0to1| = |c1 - c0|
    EXPECT_GE(s.T_0to1.t.norm(), o.min_translation_m - 1e-9);
    EXPECT_GT((s.view0.camera.K - s.view1.camera.K).norm(), 1.0);
    different_sizes += s.view0.camera.width != s.view1.camera.width ||
                       s.view0.camera.height != s.view1.camera.height;
    for (const PairView* v : {&s.view0, &s.view1}) {
      EXPECT_GE(v->camera.width, 480);
      EXPECT_LE(v->camera.width, 800);
      const double aspect = static_cast<double>(v->camera.width) / v->camera.height;
      EXPECT_GT(aspect, 4.0 / 3.0 - 0.01);
      EXPECT_LT(aspect, 16.0 / 9.0 + 0.01);
      EXPECT_EQ(v->image.cols, v->camera.width);
      EXPECT_EQ(v->image.rows, v->camera.height);
      EXPECT_EQ(v->image.type(), CV_8UC3);
      EXPECT_EQ(v->depth.type(), CV_32F);
      EXPECT_TRUE(v->image_path.empty());
    }
  }
  EXPECT_GE(different_sizes, 10);
  EXPECT_GT(largest_angle, 8.0);  // the rotations are not all tiny
}

TEST(SyntheticObject, MotionRespectsTheRotationLimit) {
  SyntheticOptions o = Small("object");
  o.max_rotation_deg = 30;
  SyntheticDataset data(o, "train");
  for (size_t i = 0; i < 8; ++i) {
    const PairSample s = data.Get(i);
    EXPECT_LE(AngleDeg(s.T_0to1.R), 30.0 + 1e-6);
    EXPECT_NEAR(s.T_0to1.R.determinant(), 1.0, 1e-9);
  }
}

TEST(SyntheticObject, BoxContainsTheProjectedObject) {
  const SyntheticOptions o = Small("object");
  SyntheticDataset data(o, "val");
  for (size_t i : {0, 5, 10, 15}) {
    const SyntheticPair pair = data.Render(i);
    const PairSample& s = pair.sample;
    SCOPED_TRACE(s.id);
    ASSERT_TRUE(s.bbox0.has_value());
    ASSERT_EQ(static_cast<int>(s.object_points.size()), o.object_points);
    const Eigen::Vector4d& box = *s.bbox0;
    EXPECT_GT(box[2] - box[0], 10);
    EXPECT_GT(box[3] - box[1], 10);
    // Object points at view 0: X0 = E_0 X_obj is unknown here, but the object's surface is
    // what view 0 sees on its mask; every mask pixel must be inside the box.
    for (int y = 0; y < s.view0.camera.height; ++y)
      for (int x = 0; x < s.view0.camera.width; ++x)
        if (pair.object_mask0.at<uchar>(y, x)) {
          ASSERT_TRUE(x >= box[0] && x <= box[2] && y >= box[1] && y <= box[3]) << x << "," << y;
        }
    // And the mask fills a good part of the box (the box is tight, not the whole image).
    const double area = (box[2] - box[0] + 1) * (box[3] - box[1] + 1);
    EXPECT_GT(cv::countNonZero(pair.object_mask0), 0.2 * area);
    EXPECT_LT(area, 0.6 * s.view0.camera.width * s.view0.camera.height);
  }
}

TEST(SyntheticObject, ModelPointsProjectInsideTheBoxAndMatchTheMask) {
  const SyntheticOptions o = Small("object");
  SyntheticDataset data(o, "test");
  for (size_t i : {2, 9}) {
    const SyntheticPair pair = data.Render(i);
    const PairSample& s = pair.sample;
    SCOPED_TRACE(s.id);
    const Eigen::Matrix3d& R0 = pair.cam_from_object[0].R;
    const Eigen::Vector3d& t0 = pair.cam_from_object[0].t;
    // T_0to1 = E_1 E_0^-1.
    EXPECT_LT((pair.cam_from_object[1].R - s.T_0to1.R * R0).norm(), 1e-9);
    EXPECT_LT((pair.cam_from_object[1].t - (s.T_0to1.R * t0 + s.T_0to1.t)).norm(), 1e-9);
    const Eigen::Vector4d& box = *s.bbox0;
    for (const Eigen::Vector3d& p : s.object_points) {
      const Eigen::Vector3d x = s.view0.camera.K * (R0 * p + t0);
      EXPECT_GE(x.x() / x.z(), box[0]);
      EXPECT_LE(x.x() / x.z(), box[2]);
      EXPECT_GE(x.y() / x.z(), box[1]);
      EXPECT_LE(x.y() / x.z(), box[3]);
    }
    // Object pixels lifted with their depth and taken to the object frame lie on the model.
    const Eigen::Matrix3d K_inv = s.view0.camera.K.inverse();
    int far = 0, total = 0;
    for (int y = 0; y < s.view0.camera.height; y += 3) {
      for (int x = 0; x < s.view0.camera.width; x += 3) {
        if (!pair.object_mask0.at<uchar>(y, x)) continue;
        const Eigen::Vector3d X0 = s.view0.depth.at<float>(y, x) * K_inv * Eigen::Vector3d(x, y, 1);
        const Eigen::Vector3d X_obj = R0.transpose() * (X0 - t0);
        double nearest = 1e9;
        for (const Eigen::Vector3d& p : s.object_points)
          nearest = std::min(nearest, (p - X_obj).norm());
        far += nearest > 0.03;
        ++total;
      }
    }
    ASSERT_GT(total, 20);
    EXPECT_LT(far, total / 50 + 1);
  }
}

TEST(SyntheticMapfree, ReferenceIsViewZeroOfEveryPairOfAScene) {
  const SyntheticOptions o = Small("mapfree");
  SyntheticDataset data(o, "test");
  const auto subsets = data.Subsets();
  ASSERT_EQ(subsets.size(), 10u);
  EXPECT_EQ(subsets[1].first, 4u);
  EXPECT_EQ(subsets[1].second, 8u);
  const PairSample a = data.Get(4), b = data.Get(7), c = data.Get(8);
  EXPECT_EQ(a.scene, b.scene);
  EXPECT_NE(a.scene, c.scene);
  EXPECT_EQ(cv::norm(a.view0.image, b.view0.image, cv::NORM_INF), 0);
  EXPECT_EQ(a.view0.camera.K, b.view0.camera.K);
  EXPECT_EQ(a.view1.camera.K, b.view1.camera.K);  // the query sequence shares its camera
  EXPECT_GT((a.T_0to1.t - b.T_0to1.t).norm(), 1e-3);
  EXPECT_LE(AngleDeg(a.T_0to1.R), o.max_rotation_deg + 1e-6);
  EXPECT_LE(b.T_0to1.t.norm(), o.max_translation_m + 1e-9);
}

double MeanSiftKeypoints(const SyntheticOptions& o, int pairs) {
  SyntheticDataset data(o, "test");
  cv::Ptr<cv::SIFT> sift = cv::SIFT::create();
  double total = 0;
  for (int i = 0; i < pairs; ++i) {
    const PairSample s = data.Get(i * 3);
    for (const PairView* v : {&s.view0, &s.view1}) {
      std::vector<cv::KeyPoint> keypoints;
      sift->detect(v->image, keypoints);
      total += keypoints.size();
    }
  }
  return total / (2 * pairs);
}

TEST(SyntheticDataset, SiftFindsAtLeast500KeypointsPerImage) {
  for (const char* task : {"scene", "object"}) {
    SyntheticOptions o = Small(task);
    o.width_range = {640, 640};
    o.aspect_range = {4.0 / 3.0, 4.0 / 3.0};
    const double mean = MeanSiftKeypoints(o, 3);
    std::cout << task << ": " << mean << " SIFT keypoints per 640x480 image\n";
    EXPECT_GE(mean, 500) << task;
  }
}

TEST(SyntheticOptions, CheckRefusesBadValues) {
  SyntheticOptions o;
  EXPECT_NO_THROW(o.Check());
  o.max_rotation_deg = 0;
  EXPECT_THROW(o.Check(), ConfigError);
  o = SyntheticOptions();
  o.width_range = {800, 480};
  try {
    o.Check();
    FAIL() << "reversed range accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "width_range");
  }
  o = SyntheticOptions();
  o.texture_size = 300;
  EXPECT_THROW(o.Check(), ConfigError);
  EXPECT_THROW(SyntheticDataset(SyntheticOptions(), "training"), Error);
}

}  // namespace
}  // namespace srpose
