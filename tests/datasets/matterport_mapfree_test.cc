// Matterport (SparsePlanes JSON) and map-free loaders on tiny fixtures.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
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

// R of a unit quaternion (w, x, y, z) through Eigen (independent of the loader's formula).
Eigen::Matrix3d EigenQuat(double w, double x, double y, double z) {
  return Eigen::Quaterniond(w, x, y, z).normalized().toRotationMatrix();
}

nlohmann::json MatterportRecord(const std::string& house, const std::string& a,
                                const std::string& b, std::vector<double> q,
                                std::vector<double> p) {
  const std::string prefix = "/Pool1/users/jinlinyi/dataset/mp3d_rpnet_v4_sep20/rgb/" + house;
  return {{"0", {{"file_name", prefix + "/" + a}, {"image_id", a}, {"height", 480}}},
          {"1", {{"file_name", prefix + "/" + b}, {"width", 640}}},
          {"rel_pose", {{"position", p}, {"rotation", q}}},
          {"gt_corrs", nlohmann::json::array()}};
}

TEST(Matterport, InvertsTheRelPoseLiterally) {
  const std::string root = testing::TempDir() + "/mp3d";
  // Second quaternion has w < 0 and is not unit: negated, then normalised.
  const nlohmann::json j = {{"data",
                             {MatterportRecord("17DRP5sb8fy", "0_0_0.png", "0_0_1.png",
                                               {0.9, 0.1, -0.3, 0.2}, {0.5, -1.0, 2.0}),
                              MatterportRecord("housetwo", "1_2_3.png", "4_5_6.png",
                                               {-2.0, 0.4, 0.2, -0.6}, {-0.1, 0.2, 0.3})}}};
  testing::WriteText(root + "/mp3d_planercnn_json/cached_set_train.json", j.dump());
  DataOptions o;
  o.name = "matterport";
  o.root = root;
  const auto dataset = MakeDataset(o, "train");
  ASSERT_EQ(dataset->Size(), 2u);
  EXPECT_EQ(dataset->SamplesPerSubset(), 0);
  const PairSample a = dataset->Get(0), b = dataset->Get(1);
  EXPECT_EQ(a.view0.image_path, root + "/rgb/17DRP5sb8fy/0_0_0.png");
  EXPECT_EQ(a.view1.name, "rgb/17DRP5sb8fy/0_0_1.png");
  EXPECT_EQ(a.scene, "17DRP5sb8fy");
  EXPECT_EQ(a.view0.camera.width, 640);
  EXPECT_DOUBLE_EQ(a.view1.camera.K(0, 0), 517.97);
  EXPECT_DOUBLE_EQ(a.view1.camera.K(1, 1), 517.97);
  EXPECT_DOUBLE_EQ(a.view0.camera.K(0, 2), 320);
  EXPECT_DOUBLE_EQ(a.view0.camera.K(1, 2), 240);
  const Eigen::Matrix3d Ra = EigenQuat(0.9, 0.1, -0.3, 0.2);
  EXPECT_LT((a.T_0to1.R - Ra.transpose()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((a.T_0to1.t + Ra.transpose() * Eigen::Vector3d(0.5, -1.0, 2.0)).norm(), 1e-6);
  const Eigen::Matrix3d Rb = EigenQuat(2.0, -0.4, -0.2, 0.6);
  EXPECT_LT((b.T_0to1.R - Rb.transpose()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_TRUE(a.augment);
  o.augment = false;
  EXPECT_FALSE(MakeDataset(o, "train")->Get(0).augment);

  testing::WriteText(root + "/mp3d_planercnn_json/cached_set_val.json", j.dump());
  EXPECT_FALSE(MakeDataset(o, "val")->Get(0).augment);
}

TEST(Matterport, RefusesMalformedFiles) {
  const std::string root = testing::TempDir() + "/mp3d";
  DataOptions o;
  o.name = "matterport";
  o.root = root;
  const std::string file = root + "/mp3d_planercnn_json/cached_set_test.json";
  std::string error = ErrorOf([&] { MakeDataset(o, "test"); });
  EXPECT_NE(error.find(file), std::string::npos) << error;
  EXPECT_NE(error.find("not found"), std::string::npos) << error;
  testing::WriteText(file, "{\"data\": [ {\"0\": ");
  error = ErrorOf([&] { MakeDataset(o, "test"); });
  EXPECT_NE(error.find("malformed JSON"), std::string::npos) << error;
  testing::WriteText(file, "{\"data\": []}");
  error = ErrorOf([&] { MakeDataset(o, "test"); });
  EXPECT_NE(error.find("no pairs in split 'test'"), std::string::npos) << error;
  auto record = MatterportRecord("h", "a.png", "b.png", {1, 0, 0, 0}, {0, 0, 0});
  record["rel_pose"]["rotation"] = {1, 0, 0};
  testing::WriteText(file, nlohmann::json{{"data", {record}}}.dump());
  error = ErrorOf([&] { MakeDataset(o, "test"); });
  EXPECT_NE(error.find("data[0].rel_pose.rotation: expected 4 numbers"), std::string::npos)
      << error;
  record = MatterportRecord("h", "a.png", "b.png", {1, 0, 0, 0}, {0, 0, 0});
  record["0"]["file_name"] = "/short/a.png";
  testing::WriteText(file, nlohmann::json{{"data", {record}}}.dump());
  error = ErrorOf([&] { MakeDataset(o, "test"); });
  EXPECT_NE(error.find("fewer than 7"), std::string::npos) << error;
}

// ---------------------------------------------------------------- map-free

struct MapFreeFixture : ::testing::Test {
  std::string root = testing::TempDir() + "/mapfree";
  std::mt19937_64 rng{testing::TestSeed()};

  // Writes poses.txt lines "name qw qx qy qz tx ty tz" and intrinsics.txt.
  static std::string PoseLine(const std::string& name, const Eigen::Quaterniond& q,
                              const Eigen::Vector3d& t) {
    std::ostringstream out;
    out.precision(17);
    out << name << " " << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << " " << t.x()
        << " " << t.y() << " " << t.z() << "\n";
    return out.str();
  }

  DataOptions Options() const {
    DataOptions o;
    o.name = "mapfree";
    o.root = root;
    return o;
  }
};

TEST_F(MapFreeFixture, TrainPairsFromOverlapsWithRelativePoses) {
  const std::string scene = root + "/train/s00000";
  std::vector<Eigen::Quaterniond> q;
  std::vector<Eigen::Vector3d> t;
  std::string poses = "# comment line\n", intrinsics = "# frame fx fy cx cy w h\n";
  const std::vector<std::string> names = {"seq0/frame_00000.jpg", "seq0/frame_00001.jpg",
                                          "seq1/frame_00002.jpg"};
  for (size_t i = 0; i < names.size(); ++i) {
    q.emplace_back(Eigen::Quaterniond(testing::RandomRotation(&rng)));
    if (q.back().w() < 0) q.back().coeffs() *= -1;
    t.push_back(testing::RandomVector(&rng));
    poses += PoseLine(names[i], q.back(), t.back());
    intrinsics += names[i] + " 590.1 591.2 269.5 359.5 540 720\n";
  }
  testing::WriteText(scene + "/poses.txt", poses);
  testing::WriteText(scene + "/intrinsics.txt", intrinsics);
  NpzArrays npz;
  npz["idxs"] =
      testing::MakeArray<int64_t>(NpyType::kInt64, {3, 4}, {0, 0, 0, 1, 0, 1, 1, 2, 0, 0, 1, 2});
  npz["overlaps"] = testing::MakeArray<double>(NpyType::kFloat64, {3}, {0.5, 0.7, 0.3});
  WriteNpz(scene + "/overlaps.npz", npz);
  const auto dataset = MakeDataset(Options(), "train");
  ASSERT_EQ(dataset->Size(), 2u);  // 0.7 is dropped (strict)
  EXPECT_EQ(dataset->SamplesPerSubset(), 200);
  const PairSample a = dataset->Get(0), b = dataset->Get(1);
  EXPECT_EQ(a.view0.image_path, scene + "/seq0/frame_00000.jpg");
  EXPECT_EQ(a.view1.image_path, scene + "/seq0/frame_00001.jpg");
  EXPECT_EQ(b.view1.name, "s00000/seq1/frame_00002.jpg");
  EXPECT_TRUE(a.augment);
  // q_01 = q_1 q_0^-1, t_01 = t_1 - q_01 t_0 (quaternion algebra, docs/DATA.md 7.2).
  const Eigen::Quaterniond q01 = q[2] * q[0].inverse();
  EXPECT_LT((b.T_0to1.R - q01.toRotationMatrix()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((b.T_0to1.t - (t[2] - q01 * t[0])).norm(), 1e-6);
  // Native 540x720: S is the identity.
  EXPECT_NEAR(a.view0.camera.K(0, 0), 590.1, 1e-12);
  EXPECT_NEAR(a.view0.camera.K(1, 2), 359.5, 1e-12);
  EXPECT_EQ(a.view0.camera.width, 540);
  EXPECT_EQ(a.view0.camera.height, 720);
}

TEST_F(MapFreeFixture, ValKeepsEveryFifthQueryAndRescalesK) {
  const std::string scene = root + "/val/s00460";
  std::string poses =
      PoseLine("seq0/frame_00000.jpg", Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero());
  std::string intrinsics = "seq0/frame_00000.jpg 600 600 270 360 1080 1440\n";
  std::vector<Eigen::Quaterniond> q;
  std::vector<Eigen::Vector3d> t;
  for (int i = 0; i < 12; ++i) {
    char name[64];
    std::snprintf(name, sizeof name, "seq1/frame_%05d.jpg", 3 * i);
    q.emplace_back(Eigen::Quaterniond(testing::RandomRotation(&rng)));
    t.push_back(testing::RandomVector(&rng));
    poses += PoseLine(name, q.back(), t.back());
    intrinsics += std::string(name) + " 600 600 270 360 1080 1440\n";
  }
  testing::WriteText(scene + "/poses.txt", poses);
  testing::WriteText(scene + "/intrinsics.txt", intrinsics);
  const auto val = MakeDataset(Options(), "val");
  ASSERT_EQ(val->Size(), 3u);  // rows 0, 5, 10
  const PairSample s = val->Get(1);
  EXPECT_EQ(s.id, "s00460/15");
  EXPECT_EQ(s.view0.image_path, scene + "/seq0/frame_00000.jpg");
  EXPECT_EQ(s.view1.image_path, scene + "/seq1/frame_00015.jpg");
  EXPECT_FALSE(s.augment);
  EXPECT_LT((s.T_0to1.R - q[5].toRotationMatrix()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((s.T_0to1.t - t[5]).norm(), 1e-6);
  // s = 0.5: fx' = 0.5 fx, cx' = 0.5 cx + 0.5 / 2 - 0.5.
  EXPECT_NEAR(s.view1.camera.K(0, 0), 300, 1e-12);
  EXPECT_NEAR(s.view1.camera.K(0, 2), 270 * 0.5 - 0.25, 1e-12);
  EXPECT_NEAR(s.view1.camera.K(1, 2), 360 * 0.5 - 0.25, 1e-12);

  // test: every query; all-zero placeholder poses give (I, 0).
  const std::string test_scene = root + "/test/s00500";
  testing::WriteText(test_scene + "/poses.txt",
                     "seq0/frame_00000.jpg 1 0 0 0 0 0 0\nseq1/frame_00001.jpg 0 0 0 0 0 0 0\n"
                     "seq1/frame_00002.jpg 0 0 0 0 0 0 0\n");
  testing::WriteText(test_scene + "/intrinsics.txt",
                     "seq0/frame_00000.jpg 600 600 270 360 540 720\n"
                     "seq1/frame_00001.jpg 600 600 270 360 540 720\n"
                     "seq1/frame_00002.jpg 600 600 270 360 540 720\n");
  const auto test = MakeDataset(Options(), "test");
  ASSERT_EQ(test->Size(), 2u);
  EXPECT_TRUE(test->Get(1).T_0to1.R.isIdentity(0));
  EXPECT_TRUE(test->Get(1).T_0to1.t.isZero(0));
}

TEST_F(MapFreeFixture, RefusesBadPosesAndMissingFiles) {
  const std::string scene = root + "/val/s00001";
  testing::WriteText(scene + "/intrinsics.txt", "seq0/frame_00000.jpg 600 600 270 360 540 720\n");
  std::string error = ErrorOf([&] { MakeDataset(Options(), "val"); });
  EXPECT_NE(error.find(scene + "/poses.txt"), std::string::npos) << error;
  EXPECT_NE(error.find("not found"), std::string::npos) << error;
  testing::WriteText(scene + "/poses.txt", "seq0/frame_00000.jpg 1 0 0 0 nan 0 0\n");
  error = ErrorOf([&] { MakeDataset(Options(), "val"); });
  EXPECT_NE(error.find("not finite"), std::string::npos) << error;
  testing::WriteText(scene + "/poses.txt", "seq0/frame_00000.jpg 1 0 0\n");
  error = ErrorOf([&] { MakeDataset(Options(), "val"); });
  EXPECT_NE(error.find("expected 'frame qw qx qy qz tx ty tz'"), std::string::npos) << error;
  testing::WriteText(scene + "/poses.txt", "seq0/frame_00000.jpg 1 0 0 0 0 0 0\n");
  error = ErrorOf([&] { MakeDataset(Options(), "val"); });
  EXPECT_NE(error.find("no pairs in split 'val'"), std::string::npos) << error;
}

}  // namespace
}  // namespace srpose
