// COLMAP custom data: text and binary sparse models give the same pairs and poses.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "srpose/datasets/common.h"
#include "srpose/datasets/options.h"
#include "srpose/datasets/pair.h"
#include "testing/dataset_fixtures.h"
#include "testing/testing.h"

namespace srpose {
namespace {

using testing::ErrorOf;

struct Image {
  int id, camera;
  Eigen::Quaterniond q;
  Eigen::Vector3d t;
  std::string name;
};

struct ColmapFixture : ::testing::Test {
  std::string root = testing::TempDir() + "/project";
  std::mt19937_64 rng{testing::TestSeed()};
  std::vector<Image> images;
  std::vector<std::vector<int>> tracks;

  void SetUp() override {
    for (int i = 1; i <= 3; ++i) {
      Eigen::Quaterniond q(testing::RandomRotation(&rng));
      images.push_back(
          {i, i, q, testing::RandomVector(&rng, 2), "im" + std::to_string(i) + ".jpg"});
    }
    const auto add = [&](int n, std::vector<int> track) {
      for (int k = 0; k < n; ++k) tracks.push_back(track);
    };
    add(20, {1, 2});  // points: image 1 = 26, image 2 = 30, image 3 = 46
    add(6, {1, 3});
    add(30, {3});
    add(10, {2, 3, 2});  // a repeated image in a track counts once
  }

  void WriteText(const std::string& dir) {
    testing::WriteText(dir + "/cameras.txt",
                       "# Camera list\n1 PINHOLE 640 480 500 510 320 240\n"
                       "2 OPENCV 800 600 600 610 400 300 0.1 0 0 0\n"
                       "3 SIMPLE_RADIAL 1024 768 700 512 384 0.01\n");
    std::ostringstream im, pts;
    im.precision(17);
    im << "# Image list\n";
    for (const auto& i : images) {
      im << i.id << " " << i.q.w() << " " << i.q.x() << " " << i.q.y() << " " << i.q.z() << " "
         << i.t.x() << " " << i.t.y() << " " << i.t.z() << " " << i.camera << " " << i.name << "\n"
         << (i.id == 2 ? "" : "100 200 -1 110 210 5") << "\n";
    }
    for (size_t p = 0; p < tracks.size(); ++p) {
      pts << p + 1 << " 1 2 3 255 0 0 0.5";
      for (const int id : tracks[p]) pts << " " << id << " 0";
      pts << "\n";
    }
    testing::WriteText(dir + "/images.txt", im.str());
    testing::WriteText(dir + "/points3D.txt", pts.str());
  }

  template <class T>
  static void Put(std::ofstream& out, T v) {
    out.write(reinterpret_cast<const char*>(&v), sizeof v);
  }

  void WriteBinary(const std::string& dir) {
    testing::WriteText(dir + "/cameras.bin", "");
    std::ofstream cams(dir + "/cameras.bin", std::ios::binary);
    Put<uint64_t>(cams, 3);
    const std::vector<std::tuple<int, int, int, int, std::vector<double>>> c = {
        {1, 1, 640, 480, {500, 510, 320, 240}},
        {2, 4, 800, 600, {600, 610, 400, 300, 0.1, 0, 0, 0}},
        {3, 2, 1024, 768, {700, 512, 384, 0.01}}};
    for (const auto& [id, model, w, h, params] : c) {
      Put<int32_t>(cams, id), Put<int32_t>(cams, model), Put<uint64_t>(cams, w),
          Put<uint64_t>(cams, h);
      for (const double p : params) Put<double>(cams, p);
    }
    std::ofstream ims(dir + "/images.bin", std::ios::binary);
    Put<uint64_t>(ims, images.size());
    for (const auto& i : images) {
      Put<int32_t>(ims, i.id);
      for (const double v : {i.q.w(), i.q.x(), i.q.y(), i.q.z(), i.t.x(), i.t.y(), i.t.z()}) {
        Put<double>(ims, v);
      }
      Put<int32_t>(ims, i.camera);
      ims.write(i.name.c_str(), i.name.size() + 1);
      Put<uint64_t>(ims, 1);
      Put<double>(ims, 10.0), Put<double>(ims, 20.0), Put<int64_t>(ims, -1);
    }
    std::ofstream pts(dir + "/points3D.bin", std::ios::binary);
    Put<uint64_t>(pts, tracks.size());
    for (size_t p = 0; p < tracks.size(); ++p) {
      Put<uint64_t>(pts, p + 1);
      for (int k = 0; k < 3; ++k) Put<double>(pts, 1.0);
      for (int k = 0; k < 3; ++k) Put<uint8_t>(pts, 7);
      Put<double>(pts, 0.5);
      Put<uint64_t>(pts, tracks[p].size());
      for (const int id : tracks[p]) Put<int32_t>(pts, id), Put<int32_t>(pts, 0);
    }
  }

  DataOptions Options(const std::string& model) const {
    DataOptions o;
    o.name = "colmap";
    o.root = root;
    o.colmap.model = model;
    return o;
  }

  void ExpectPair(const PairSample& s, int a, int b) const {
    const Image& i = images[a - 1];
    const Image& j = images[b - 1];
    // X_j = R_j R_i^T (X_i - t_i) + t_j.
    const Eigen::Matrix3d Ri = i.q.toRotationMatrix(), Rj = j.q.toRotationMatrix();
    EXPECT_LT((s.T_0to1.R - Rj * Ri.transpose()).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((s.T_0to1.t - (j.t - Rj * Ri.transpose() * i.t)).norm(), 1e-9);
    EXPECT_EQ(s.view0.image_path, root + "/images/" + i.name);
    EXPECT_EQ(s.view1.image_path, root + "/images/" + j.name);
  }
};

TEST_F(ColmapFixture, TextAndBinaryModelsGiveTheSamePairs) {
  WriteText(root + "/sparse/0");
  WriteBinary(root + "/sparse/bin");
  for (const std::string& model : {std::string(""), root + "/sparse/bin"}) {
    const auto dataset = MakeDataset(Options(model), "test");
    // (1, 2): 20 / 26; (1, 3): 6 shared < min_shared_points 10; (2, 3): 10 / 30.
    ASSERT_EQ(dataset->Size(), 2u) << model;
    const PairSample a = dataset->Get(0), b = dataset->Get(1);
    ExpectPair(a, 1, 2);
    ExpectPair(b, 2, 3);
    EXPECT_EQ(a.view0.camera.width, 640);
    EXPECT_EQ(a.view1.camera.height, 600);
    EXPECT_DOUBLE_EQ(a.view1.camera.K(0, 0), 600);
    EXPECT_DOUBLE_EQ(a.view1.camera.K(1, 1), 610);
    EXPECT_DOUBLE_EQ(b.view1.camera.K(0, 0), 700);  // SIMPLE_RADIAL: fx = fy = f
    EXPECT_DOUBLE_EQ(b.view1.camera.K(1, 1), 700);
    EXPECT_DOUBLE_EQ(b.view1.camera.K(1, 2), 384);
  }
}

TEST_F(ColmapFixture, OverlapRangeAndSplits) {
  WriteText(root + "/sparse/0");
  DataOptions o = Options("");
  o.colmap.max_overlap = 0.5;
  EXPECT_EQ(MakeDataset(o, "test")->Size(), 1u);  // 20 / 26 = 0.77 > 0.5
  o = Options("");
  o.colmap.val_every = 2;
  const auto val = MakeDataset(o, "val");
  const auto train = MakeDataset(o, "train");
  ASSERT_EQ(val->Size(), 1u);
  ASSERT_EQ(train->Size(), 1u);
  EXPECT_EQ(val->Get(0).id, "1_2");
  EXPECT_EQ(train->Get(0).id, "2_3");
  o.colmap.min_shared_points = 5;
  EXPECT_EQ(MakeDataset(o, "test")->Size(), 3u);
}

TEST_F(ColmapFixture, RefusesBadModels) {
  WriteText(root + "/sparse/0");
  testing::WriteText(root + "/sparse/0/cameras.txt", "1 OPENCV_FISHEYE 640 480 1 2 3 4 0 0 0 0\n");
  std::string error = ErrorOf([&] { MakeDataset(Options(""), "test"); });
  EXPECT_NE(error.find("unsupported camera model OPENCV_FISHEYE"), std::string::npos) << error;
  testing::WriteText(root + "/sparse/0/cameras.txt", "1 PINHOLE 640 480 500 320 240\n");
  error = ErrorOf([&] { MakeDataset(Options(""), "test"); });
  EXPECT_NE(error.find("PINHOLE needs 4 parameters"), std::string::npos) << error;
  WriteBinary(root + "/sparse/bin");
  std::filesystem::resize_file(root + "/sparse/bin/images.bin", 30);
  error = ErrorOf([&] { MakeDataset(Options(root + "/sparse/bin"), "test"); });
  EXPECT_NE(error.find("images.bin: truncated"), std::string::npos) << error;
}

}  // namespace
}  // namespace srpose
