// HO3D (meta pickles converted by our script) and Linemod (BOP) loaders.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <sstream>

#include "srpose/datasets/common.h"
#include "srpose/datasets/options.h"
#include "srpose/datasets/pair.h"
#include "testing/dataset_fixtures.h"
#include "testing/testing.h"

namespace srpose {
namespace {

namespace fs = std::filesystem;
using testing::ErrorOf;

Eigen::Matrix3d CvRodrigues(const Eigen::Vector3d& r) {
  cv::Mat R;
  cv::Rodrigues(cv::Vec3d(r.x(), r.y(), r.z()), R);
  Eigen::Matrix3d out;
  cv::cv2eigen(R, out);
  return out;
}

// Mask of size 320x240 with an object rectangle [c0, c1] x [r0, r1] (inclusive).
void WriteSeg(const std::string& path, int c0, int r0, int c1, int r1) {
  fs::create_directories(fs::path(path).parent_path());
  cv::Mat seg(240, 320, CV_8UC3, cv::Scalar(0, 0, 255));
  seg(cv::Rect(c0, r0, c1 - c0 + 1, r1 - r0 + 1)).setTo(cv::Scalar(0, 255, 0));
  ASSERT_TRUE(cv::imwrite(path, seg));
}

struct HO3DFixture : ::testing::Test {
  std::string dir = testing::TempDir();
  std::string root = dir + "/ho3d";
  // Rotation vectors about z: 0, 20, 50 degrees (f0-f2 differ by 50 > 45).
  std::vector<Eigen::Vector3d> rvec = {{0, 0, 0}, {0, 0, 20 * M_PI / 180}, {0, 0, 50 * M_PI / 180}};
  std::vector<Eigen::Vector3d> tvec = {{0.1, 0.2, -0.5}, {0.0, 0.1, -0.6}, {-0.1, 0.0, -0.55}};

  void SetUp() override {
    std::ostringstream py;
    py.precision(17);
    py << "import numpy as np, pickle, os\n"
       << "def write(seq, frame, meta):\n"
       << "  d = '" << root << "/train/%s/meta' % seq\n  os.makedirs(d, exist_ok=True)\n"
       << "  with open(d + '/%s.pkl' % frame, 'wb') as f: pickle.dump(meta, f, protocol=2)\n"
       << "K = np.array([[614.6, 0, 320.2], [0, 615.1, 241.3], [0, 0, 1]])\n";
    for (int i = 0; i < 3; ++i) {
      py << "write('ABF10', '000" << i << "', {'camMat': K, 'objRot': np.array([[" << rvec[i].x()
         << "], [" << rvec[i].y() << "], [" << rvec[i].z() << "]]), 'objTrans': np.array(["
         << tvec[i].x() << ", " << tvec[i].y() << ", " << tvec[i].z()
         << "]), 'objCorners3DRest': np.zeros((8, 3)), 'objName': '003_cracker_box',"
         << " 'handPose': np.zeros(48)})\n";
    }
    py << "write('ABF10', '0003', {'camMat': None, 'objRot': np.zeros(3), 'objTrans': np.zeros(3),"
       << " 'objCorners3DRest': None, 'objName': '003_cracker_box'})\n"
       << "write('ABF10', '0004', {'camMat': K, 'objRot': np.zeros(3), 'objTrans': np.ones(3),"
       << " 'objCorners3DRest': None, 'objName': '003_cracker_box'})\n"
       << "write('MC1', '0000', {'camMat': K, 'objRot': np.zeros(3), 'objTrans': np.ones(3),"
       << " 'objCorners3DRest': None, 'objName': '003_cracker_box'})\n";
    ASSERT_EQ(testing::RunPython(dir, py.str()), 0) << testing::ReadLog(dir);
    for (int i = 0; i < 3; ++i) {
      WriteSeg(root + "/train/ABF10/seg/000" + std::to_string(i) + ".png", 10 + i, 20, 60, 90);
    }
    WriteSeg(root + "/train/ABF10/seg/0004.png", 5, 5, 8, 8);  // 16 pixels < 100: dropped
  }

  DataOptions Options() const {
    DataOptions o;
    o.name = "ho3d";
    o.root = root;
    return o;
  }
};

TEST_F(HO3DFixture, UnconvertedMetaIsRefusedWithTheCommand) {
  const std::string error = ErrorOf([&] { MakeDataset(Options(), "train"); });
  EXPECT_NE(error.find("/usr/bin/python3 scripts/convert_ho3d_meta.py " + root), std::string::npos)
      << error;
}

TEST_F(HO3DFixture, TrainPairsKeepGlPosesAndMaskBoxes) {
  std::string out;
  ASSERT_EQ(testing::RunCommand("/usr/bin/python3 " + testing::SourceDir() +
                                    "/scripts/convert_ho3d_meta.py " + root,
                                &out),
            0)
      << out;
  const auto dataset = MakeDataset(Options(), "train");
  // Frames 0, 1, 2 kept (3: no camMat, 4: small mask); MC1 held out; (0, 2) is 50 deg.
  ASSERT_EQ(dataset->Size(), 2u);
  EXPECT_EQ(dataset->SamplesPerSubset(), 4000);
  const PairSample a = dataset->Get(0), b = dataset->Get(1);
  EXPECT_EQ(a.id, "ABF10/0000_0001");
  EXPECT_EQ(b.id, "ABF10/0001_0002");
  EXPECT_EQ(a.view0.image_path, root + "/train/ABF10/rgb/0000.jpg");
  EXPECT_NEAR(a.view1.camera.K(0, 0), 614.6, 1e-12);
  EXPECT_NEAR(a.view1.camera.K(1, 2), 241.3, 1e-12);
  const Eigen::Matrix3d R1 = CvRodrigues(rvec[1]), R2 = CvRodrigues(rvec[2]);
  EXPECT_LT((b.T_0to1.R - R2 * R1.transpose()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((b.T_0to1.t - (tvec[2] - R2 * R1.transpose() * tvec[1])).norm(), 1e-6);
  // Mask 320x240: scale 2; (c_min, r_min, c_max, r_max) of frame 1 = (11, 20, 60, 90).
  ASSERT_TRUE(b.bbox0.has_value());
  EXPECT_EQ(*b.bbox0, Eigen::Vector4d(22, 40, 120, 180));
}

TEST_F(HO3DFixture, TestJsonNeedsModelPoints) {
  const std::string assets = dir + "/ho3d_test_3000";
  const nlohmann::json j = {
      {"0",
       {{"pair_names", {"train/MC1/rgb/0000.jpg", "train/MC1/rgb/0005.jpg"}},
        {"rotation", {{1, 0, 0}, {0, 0, -1}, {0, 1, 0}}},
        {"translation", {0.01, 0.02, 0.03}},
        {"intrinsics", {{614, 0, 320, 0, 615, 240, 0, 0, 1}, {614, 0, 320, 0, 615, 240, 0, 0, 1}}},
        {"bboxes", {{10, 20, 30, 40}, {11, 21, 31, 41}}},
        {"objName", {"003_cracker_box"}}}}};
  testing::WriteText(assets + "/ho3d_test.json", j.dump());
  DataOptions o = Options();
  o.test_index = assets;
  std::string error = ErrorOf([&] { MakeDataset(o, "test"); });
  EXPECT_NE(error.find("models/003_cracker_box/points.xyz"), std::string::npos) << error;
  testing::WriteText(root + "/models/003_cracker_box/points.xyz", "0.1 0.2 0.3\n-0.1 0 0.05\n");
  const PairSample s = MakeDataset(o, "test")->Get(0);
  EXPECT_EQ(s.view1.image_path, root + "/train/MC1/rgb/0005.jpg");
  EXPECT_EQ(s.T_0to1.R(1, 2), -1);
  EXPECT_EQ(*s.bbox0, Eigen::Vector4d(10, 20, 30, 40));
  ASSERT_EQ(s.object_points.size(), 2u);
  EXPECT_EQ(s.object_points[1], Eigen::Vector3d(-0.1, 0, 0.05));
}

// ---------------------------------------------------------------- Linemod

nlohmann::json Instance(int obj, const Eigen::Matrix3d& R, const Eigen::Vector3d& t_mm) {
  std::vector<double> r;
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k) r.push_back(R(i, k));
  }
  return {{"cam_R_m2c", r}, {"cam_t_m2c", {t_mm.x(), t_mm.y(), t_mm.z()}}, {"obj_id", obj}};
}

nlohmann::json Info(double visib, std::vector<int> box) {
  return {{"bbox_obj", box}, {"bbox_visib", box}, {"visib_fract", visib}};
}

TEST(Linemod, TrainTablesAnglesVisibilityAndSkipRule) {
  const std::string root = testing::TempDir() + "/lm";
  const std::string scene = root + "/train_pbr/000000";
  const auto Rz = [](double deg) {
    return Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  };
  const std::vector<double> angle = {0, 10, 20, 70};
  const std::vector<double> visib = {0.9, 0.8, 0.5, 0.95};
  nlohmann::json gt, info, camera;
  for (int f = 0; f < 4; ++f) {
    const std::string key = std::to_string(f);
    // json::array: a one-element brace list is a copy under clang, an array under gcc.
    gt[key] =
        nlohmann::json::array({Instance(1, Rz(angle[f]), Eigen::Vector3d(10.0 * f, -20, 700))});
    info[key] = nlohmann::json::array({Info(visib[f], {100 + f, 50, 40, 60})});
    if (f < 2) {  // object 2 only in frames 0, 1: (2, scene 0) is skipped
      gt[key].push_back(Instance(2, Rz(0), Eigen::Vector3d(0, 0, 800)));
      info[key].push_back(Info(1.0, {1, 1, 5, 5}));
    }
    camera[key] = {{"cam_K", {572.4, 0, 325.3, 0, 573.6, 242.0, 0, 0, 1}}, {"depth_scale", 0.1}};
  }
  testing::WriteText(scene + "/scene_gt.json", gt.dump());
  testing::WriteText(scene + "/scene_gt_info.json", info.dump());
  testing::WriteText(scene + "/scene_camera.json", camera.dump());
  testing::WriteText(root + "/models_eval/obj_000001.ply",
                     "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n"
                     "property float y\nproperty float z\nproperty float nx\n"
                     "element face 0\nproperty list uchar int vertex_indices\nend_header\n"
                     "10 20 30 0\n-5 0 2.5 1\n");
  DataOptions o;
  o.name = "linemod";
  o.root = root;
  o.linemod.num_objects = 2;
  const auto dataset = MakeDataset(o, "train");
  // Kept frames 0, 1, 3 (frame 2 visib 0.5); pairs < 45 deg: (0, 1) only.
  ASSERT_EQ(dataset->Size(), 1u);
  EXPECT_EQ(dataset->Subsets().size(), 1u);
  const PairSample s = dataset->Get(0);
  EXPECT_EQ(s.view0.image_path, scene + "/rgb/000000.jpg");
  EXPECT_EQ(s.view1.image_path, scene + "/rgb/000001.jpg");
  EXPECT_NEAR(s.view0.camera.K(1, 1), 573.6, 1e-12);
  EXPECT_EQ(*s.bbox0, Eigen::Vector4d(100, 50, 140, 110));
  EXPECT_LT((s.T_0to1.R - Rz(10)).cwiseAbs().maxCoeff(), 1e-6);
  // t = t_1 - R t_0 in metres.
  const Eigen::Vector3d t =
      Eigen::Vector3d(0.010, -0.020, 0.7) - Rz(10) * Eigen::Vector3d(0, -0.02, 0.7);
  EXPECT_LT((s.T_0to1.t - t).norm(), 1e-6);
  ASSERT_EQ(s.object_points.size(), 2u);
  EXPECT_LT((s.object_points[1] - Eigen::Vector3d(-0.005, 0, 0.0025)).norm(), 1e-9);

  o.linemod.max_angle_deg = 80;
  EXPECT_EQ(MakeDataset(o, "train")->Size(), 3u);  // (0, 1), (0, 3), (1, 3)
}

TEST(Linemod, TestJsonAndBadFiles) {
  const std::string root = testing::TempDir() + "/lm";
  const std::string assets = root + "/linemod_test_1500";
  nlohmann::json record = {
      {"pair_names", {"test/000005/rgb/000010.png", "test/000005/rgb/000020.png"}},
      {"rotation", {1, 0, 0, 0, 1, 0, 0, 0, 1}},
      {"translation", {0.1, 0, 0}},
      {"intrinsics",
       {{572.41138, 0, 325.26111, 0, 573.57043, 242.049, 0, 0, 1},
        {572.41138, 0, 325.26111, 0, 573.57043, 242.049, 0, 0, 1}}},
      {"bboxes", {{74, 0, 200, 383}, {80, 3, 210, 300}}},
      {"object_scale", 0.01},
      {"depth_scale", {1.0, 1.0}}};
  testing::WriteText(assets + "/linemod_test.json", nlohmann::json{{"0", record}}.dump());
  DataOptions o;
  o.name = "linemod";
  o.root = root;
  std::string error = ErrorOf([&] { MakeDataset(o, "test"); });
  EXPECT_NE(error.find("models_eval/obj_000005.ply"), std::string::npos) << error;
  testing::WriteText(root + "/models_eval/obj_000005.ply",
                     "ply\nformat ascii 1.0\nelement vertex 1\nproperty double x\n"
                     "property double y\nproperty double z\nend_header\n1000 0 -1000\n");
  const PairSample s = MakeDataset(o, "val")->Get(0);
  EXPECT_EQ(s.scene, "obj000005");
  EXPECT_EQ(*s.bbox0, Eigen::Vector4d(74, 0, 200, 383));
  EXPECT_EQ(s.object_points[0], Eigen::Vector3d(1, 0, -1));
  record["rotation"] = {1, 0, 0, 0, 1, 0, 0, 0, -1};  // det -1: a reflection
  testing::WriteText(assets + "/linemod_test.json", nlohmann::json{{"0", record}}.dump());
  error = ErrorOf([&] { MakeDataset(o, "test"); });
  EXPECT_NE(error.find("linemod_test.json: 0"), std::string::npos) << error;
  EXPECT_NE(error.find("not a rotation"), std::string::npos) << error;
}

}  // namespace
}  // namespace srpose
