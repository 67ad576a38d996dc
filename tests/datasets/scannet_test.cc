// ScanNet loader on a tiny fixture in the LoFTR / ScanNet-1500 layout.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "srpose/datasets/common.h"
#include "srpose/datasets/options.h"
#include "srpose/datasets/pair.h"
#include "testing/dataset_fixtures.h"
#include "testing/testing.h"

namespace srpose {
namespace {

namespace fs = std::filesystem;
using testing::ErrorOf;

Eigen::Matrix3d IndexK() {
  Eigen::Matrix3d K;
  K << 575.664, 0, 320.541, 0, 577.0, 242.1, 0, 0, 1;
  return K;
}

struct ScanNetFixture : ::testing::Test {
  std::string root;
  std::mt19937_64 rng{testing::TestSeed()};
  // world_from_cam of frames 0, 15, 30 (rotation, centre).
  std::map<int, std::pair<Eigen::Matrix3d, Eigen::Vector3d>> world_from_cam;

  void SetUp() override {
    root = testing::TempDir() + "/scannet";
    for (const int frame : {0, 15, 30}) {
      const Eigen::Matrix3d R = testing::RandomRotation(&rng);
      const Eigen::Vector3d c = testing::RandomVector(&rng, 3);
      AddFrame("train/scene0000_00", frame, R, c, 640, 480);
    }
    NpzArrays intrinsics;
    const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> Kr = IndexK();
    const std::vector<double> k(Kr.data(), Kr.data() + 9);
    intrinsics["scene0000_00"] = testing::MakeArray(NpyType::kFloat64, {3, 3}, k);
    fs::create_directories(root + "/index");
    WriteNpz(root + "/index/intrinsics.npz", intrinsics);
    WritePairs(root + "/index/scene_data/train/a.npz", {{0, 0, 0, 15}, {0, 0, 0, 30}}, {0.5, 0.3});
    WritePairs(root + "/index/scene_data/train/b.npz", {{0, 0, 15, 30}}, {0.6});
    testing::WriteText(root + "/index/scene_data/train_list/scannet_all.txt", "a.npz\nb.npz 12\n");
  }

  void AddFrame(const std::string& scene_dir, int frame, const Eigen::Matrix3d& R,
                const Eigen::Vector3d& c, int width, int height) {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = R;
    m.topRightCorner<3, 1>() = c;
    world_from_cam[frame] = {R, c};
    testing::WriteText(root + "/" + scene_dir + "/pose/" + std::to_string(frame) + ".txt",
                       testing::Matrix4Text(m));
    testing::WriteImage(root + "/" + scene_dir + "/color/" + std::to_string(frame) + ".jpg", width,
                        height, frame);
  }

  static void WritePairs(const std::string& path, const std::vector<std::vector<uint16_t>>& rows,
                         const std::vector<double>& score) {
    std::vector<uint16_t> flat;
    for (const auto& r : rows) flat.insert(flat.end(), r.begin(), r.end());
    NpzArrays arrays;
    arrays["name"] =
        testing::MakeArray(NpyType::kUInt16, {static_cast<int64_t>(rows.size()), 4}, flat);
    if (!score.empty()) {
      arrays["score"] =
          testing::MakeArray(NpyType::kFloat64, {static_cast<int64_t>(score.size())}, score);
    }
    fs::create_directories(fs::path(path).parent_path());
    WriteNpz(path, arrays);
  }

  DataOptions Options() const {
    DataOptions o;
    o.name = "scannet";
    o.root = root;
    return o;
  }

  // Expected T_0to1 from the two world_from_cam poses: X_w = R_i X_i + c_i, so
  // X_1 = R_1^T (R_0 X_0 + c_0 - c_1).
  void ExpectPose(const PairSample& s, int f0, int f1) const {
    const auto& [R0, c0] = world_from_cam.at(f0);
    const auto& [R1, c1] = world_from_cam.at(f1);
    EXPECT_LT((s.T_0to1.R - R1.transpose() * R0).cwiseAbs().maxCoeff(), 1e-6);
    EXPECT_LT((s.T_0to1.t - R1.transpose() * (c0 - c1)).cwiseAbs().maxCoeff(), 1e-6);
  }
};

TEST_F(ScanNetFixture, TrainPairsFilteredByScoreOneSubsetPerNpz) {
  const auto dataset = MakeDataset(Options(), "train");
  ASSERT_EQ(dataset->Size(), 2u);  // (0, 30) has score 0.3 <= 0.4
  EXPECT_EQ(dataset->Subsets(), (std::vector<std::pair<size_t, size_t>>{{0, 1}, {1, 2}}));
  EXPECT_EQ(dataset->SamplesPerSubset(), 200);
  const PairSample a = dataset->Get(0);
  EXPECT_EQ(a.scene, "scene0000_00");
  EXPECT_EQ(a.view0.image_path, root + "/train/scene0000_00/color/0.jpg");
  EXPECT_EQ(a.view1.image_path, root + "/train/scene0000_00/color/15.jpg");
  EXPECT_EQ(a.view0.camera.width, 640);
  EXPECT_EQ(a.view0.camera.height, 480);
  EXPECT_LT((a.view0.camera.K - IndexK()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((a.view1.camera.K - IndexK()).cwiseAbs().maxCoeff(), 1e-12);
  ExpectPose(a, 0, 15);
  ExpectPose(dataset->Get(1), 15, 30);
  EXPECT_TRUE(a.metric);
}

TEST_F(ScanNetFixture, OverlapThresholdIsAnOption) {
  DataOptions o = Options();
  o.scannet.min_overlap_train = 0.2;
  EXPECT_EQ(MakeDataset(o, "train")->Size(), 3u);
  o.scannet.min_overlap_train = 0.5;  // strict: 0.5 is dropped
  EXPECT_EQ(MakeDataset(o, "train")->Size(), 1u);
}

// A plane Z_0 = 2 m in camera 0: lifting a view-0 pixel with its depth and moving it by
// T_0to1 must land where view 1 sees the same plane point at the depth view 1 measures.
TEST_F(ScanNetFixture, DepthLiftedPixelLandsOnTheSamePlanePointInView1) {
  const Eigen::Matrix3d R0 = world_from_cam[0].first;
  const Eigen::Vector3d c0 = world_from_cam[0].second;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.15, Eigen::Vector3d(0.2, 1, 0.1).normalized())
                                .toRotationMatrix();  // R_0to1
  const Eigen::Vector3d t(0.25, -0.1, 0.05);          // t_0to1
  // world_from_cam1 = world_from_cam0 * cam0_from_cam1, cam0_from_cam1 = (R^T, -R^T t).
  AddFrame("train/scene0000_00", 45, R0 * R.transpose(), c0 - R0 * R.transpose() * t, 640, 480);
  WritePairs(root + "/index/scene_data/train/c.npz", {{0, 0, 0, 45}}, {0.9});
  testing::WriteText(root + "/index/scene_data/train_list/scannet_all.txt", "c.npz\n");
  const Eigen::Matrix3d K = IndexK();
  const Eigen::Vector3d n1 = R * Eigen::Vector3d::UnitZ();
  const double d1 = 2.0 + n1.dot(t);
  cv::Mat depth0(480, 640, CV_16U, cv::Scalar(2000)), depth1(480, 640, CV_16U);
  for (int v = 0; v < 480; ++v) {
    for (int u = 0; u < 640; ++u) {
      const Eigen::Vector3d ray = K.inverse() * Eigen::Vector3d(u, v, 1);
      depth1.at<uint16_t>(v, u) = static_cast<uint16_t>(std::lround(1000 * d1 / n1.dot(ray)));
    }
  }
  const auto dataset = MakeDataset(Options(), "train");
  const PairSample s = dataset->Get(0);
  fs::create_directories(fs::path(s.view0.depth_path).parent_path());
  ASSERT_TRUE(cv::imwrite(s.view0.depth_path, depth0)) << s.view0.depth_path;
  ASSERT_TRUE(cv::imwrite(s.view1.depth_path, depth1));
  const cv::Mat read0 = cv::imread(s.view0.depth_path, cv::IMREAD_UNCHANGED);
  const cv::Mat read1 = cv::imread(s.view1.depth_path, cv::IMREAD_UNCHANGED);
  int checked = 0;
  for (int v = 40; v < 480; v += 97) {
    for (int u = 30; u < 640; u += 131) {
      const double z0 = read0.at<uint16_t>(v, u) / 1000.0;
      const Eigen::Vector3d X0 = z0 * (s.view0.camera.K.inverse() * Eigen::Vector3d(u, v, 1));
      const Eigen::Vector3d X1 = s.T_0to1.R * X0 + s.T_0to1.t;
      const Eigen::Vector3d p = s.view1.camera.K * X1;
      const double u1 = p.x() / p.z(), v1 = p.y() / p.z();
      if (u1 < 0 || v1 < 0 || u1 > 639 || v1 > 479) continue;
      const double z1 =
          read1.at<uint16_t>(static_cast<int>(std::lround(v1)), static_cast<int>(std::lround(u1))) /
          1000.0;
      EXPECT_NEAR(z1, X1.z(), 0.01) << "pixel " << u << "," << v;
      ++checked;
    }
  }
  EXPECT_GT(checked, 10);
}

TEST_F(ScanNetFixture, TestSplitUsesTheOfficialAssetsAndRescalesKToTheStoredImage) {
  const std::string assets = fs::path(root).parent_path().string() + "/scannet_test_1500";
  const Eigen::Matrix3d R = testing::RandomRotation(&rng);
  AddFrame("test/scene0707_00", 0, R, Eigen::Vector3d(1, 2, 3), 1296, 968);
  AddFrame("test/scene0707_00", 15, R, Eigen::Vector3d(1, 2, 3.5), 1296, 968);
  WritePairs(assets + "/test.npz", {{707, 0, 0, 15}}, {});
  testing::WriteText(assets + "/scannet_test.txt", "test.npz");
  Eigen::Matrix<double, 3, 3, Eigen::RowMajor> Kr = IndexK();
  NpzArrays intrinsics;
  intrinsics["scene0707_00"] =
      testing::MakeArray(NpyType::kFloat64, {3, 3}, std::vector<double>(Kr.data(), Kr.data() + 9));
  WriteNpz(assets + "/intrinsics.npz", intrinsics);
  DataOptions o = Options();
  o.test_index = assets;
  const auto dataset = MakeDataset(o, "test");
  ASSERT_EQ(dataset->Size(), 1u);
  const PairSample s = dataset->Get(0);
  EXPECT_EQ(s.view0.camera.width, 1296);
  EXPECT_EQ(s.view0.camera.height, 968);
  // A 3D point projects with the stored-size K exactly where the 640x480 K puts it, scaled.
  const Eigen::Vector3d X(0.3, -0.2, 2.5);
  const Eigen::Vector3d p640 = IndexK() * X, p = s.view0.camera.K * X;
  EXPECT_NEAR(p.x() / p.z(), p640.x() / p640.z() * 1296.0 / 640.0, 1e-9);
  EXPECT_NEAR(p.y() / p.z(), p640.y() / p640.z() * 968.0 / 480.0, 1e-9);
  EXPECT_LT((s.T_0to1.R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((s.T_0to1.t - R.transpose() * Eigen::Vector3d(0, 0, -0.5)).norm(), 1e-6);
  EXPECT_EQ(dataset->SamplesPerSubset(), 0);
}

TEST_F(ScanNetFixture, RefusesBadFilesNamingThem) {
  const auto dataset = MakeDataset(Options(), "train");
  const std::string pose = root + "/train/scene0000_00/pose/15.txt";
  const std::string good_pose = testing::ReadText(pose);
  testing::WriteText(pose, "1 0 0 0\n0 1 0 0\n0 0 nan 0\n0 0 0 1\n");
  std::string error = ErrorOf([&] { dataset->Get(0); });
  EXPECT_NE(error.find(pose), std::string::npos) << error;
  EXPECT_NE(error.find("not finite"), std::string::npos) << error;

  testing::WriteText(pose, "2 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
  error = ErrorOf([&] { dataset->Get(0); });
  EXPECT_NE(error.find("not a rotation"), std::string::npos) << error;

  testing::WriteText(pose, "1 0 0 0\n0 1 0 0\n0 0 1 0\n");
  error = ErrorOf([&] { dataset->Get(0); });
  EXPECT_NE(error.find("expected 16 numbers"), std::string::npos) << error;

  testing::WriteText(pose, good_pose);
  fs::remove(root + "/train/scene0000_00/color/0.jpg");
  error = ErrorOf([&] { dataset->Get(1); });
  EXPECT_EQ(error, "");
  error = ErrorOf([&] { dataset->Get(0); });
  EXPECT_NE(error.find("color/0.jpg"), std::string::npos) << error;
  EXPECT_NE(error.find("not found"), std::string::npos) << error;

  testing::WriteText(root + "/index/scene_data/train/b.npz", "this is not a zip");
  error = ErrorOf([&] { MakeDataset(Options(), "train"); });
  EXPECT_NE(error.find("b.npz"), std::string::npos) << error;

  DataOptions o = Options();
  o.scannet.min_overlap_train = 0.99;
  WritePairs(root + "/index/scene_data/train/b.npz", {{0, 0, 15, 30}}, {0.6});
  error = ErrorOf([&] { MakeDataset(o, "train"); });
  EXPECT_NE(error.find("no pairs in split 'train'"), std::string::npos) << error;

  WritePairs(root + "/index/scene_data/train/b.npz", {{3, 1, 15, 30}}, {0.6});
  error = ErrorOf([&] { MakeDataset(Options(), "train"); });
  EXPECT_NE(error.find("no intrinsics for scene0003_01"), std::string::npos) << error;
}

}  // namespace
}  // namespace srpose
