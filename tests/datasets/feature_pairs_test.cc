// data.name features: pair files round-trip, are read in file-name order, and every key is
// checked (one message naming the file and the key).
#include "srpose/datasets/feature_pairs.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <random>

#include "srpose/core/npz.h"
#include "srpose/geometry/camera.h"
#include "testing/dataset_fixtures.h"
#include "testing/testing.h"

namespace srpose {
namespace {

PairFeatures RandomPair(std::mt19937_64* rng, int n0, int n1, int dim, bool box) {
  PairFeatures f;
  f.keypoints0 = torch::rand({n0, 2}) * 300;
  f.keypoints1 = torch::rand({n1, 2}) * 300;
  f.descriptors0 = torch::nn::functional::normalize(
      torch::randn({n0, dim}), torch::nn::functional::NormalizeFuncOptions().dim(1));
  f.descriptors1 = torch::randn({n1, dim});
  f.camera0.K = geometry::MakeK(500.25, 510.5, 160.125, 120.0);
  f.camera1.K = geometry::MakeK(450.0, 455.0, 150.0, 118.5);
  f.camera0.width = 320, f.camera0.height = 240, f.camera1.width = 300, f.camera1.height = 236;
  f.T_0to1.R = testing::RandomRotation(rng, 0.5);
  f.T_0to1.t = testing::RandomVector(rng, 0.7);
  if (box) f.bbox0 = Eigen::Vector4d(10.5, 20, 200, 180.25);
  return f;
}

TEST(FeaturePairs, WriteThenReadGivesTheSamePair) {
  std::mt19937_64 rng(testing::TestSeed());
  const std::string path = testing::TempDir() + "/pair.npz";
  for (bool box : {false, true}) {
    const PairFeatures f = RandomPair(&rng, 17, 9, 64, box);
    WriteFeaturePair(path, f);
    const PairSample s = ReadFeaturePair(path);
    EXPECT_EQ(s.id, "pair");
    EXPECT_TRUE(torch::equal(s.view0.keypoints, f.keypoints0));
    EXPECT_TRUE(torch::equal(s.view1.keypoints, f.keypoints1));
    EXPECT_TRUE(torch::equal(s.view0.descriptors, f.descriptors0));
    EXPECT_TRUE(torch::equal(s.view1.descriptors, f.descriptors1));
    EXPECT_EQ(s.view0.camera.K, f.camera0.K);  // float64 on disk: exactly the loader's values
    EXPECT_EQ(s.view1.camera.K, f.camera1.K);
    EXPECT_EQ(s.T_0to1.R, f.T_0to1.R);
    EXPECT_EQ(s.T_0to1.t, f.T_0to1.t);
    EXPECT_EQ(s.view0.camera.width, 320);
    EXPECT_EQ(s.view1.camera.height, 236);
    ASSERT_EQ(s.bbox0.has_value(), box);
    if (box) {
      EXPECT_EQ(*s.bbox0, *f.bbox0);
    }
    EXPECT_TRUE(s.view0.image_path.empty() && s.view0.image.empty());
  }
}

TEST(FeaturePairs, SplitFolderIsReadInFileNameOrder) {
  std::mt19937_64 rng(testing::TestSeed());
  const std::string root = testing::TempDir();
  std::filesystem::create_directories(root + "/val");
  std::vector<PairFeatures> pairs;
  for (const char* name : {"b", "a", "c"}) {
    pairs.push_back(RandomPair(&rng, 5, 6, 8, false));
    WriteFeaturePair(root + "/val/" + name + ".npz", pairs.back());
  }
  testing::WriteText(root + "/val/notes.txt", "not a pair");
  DataOptions options;
  options.name = "features";
  options.root = root;
  const auto dataset = MakeDataset(options, "val");
  ASSERT_EQ(dataset->Size(), 3u);
  EXPECT_EQ(dataset->Get(0).id, "a");
  EXPECT_TRUE(torch::equal(dataset->Get(0).view0.keypoints, pairs[1].keypoints0));
  EXPECT_EQ(dataset->Get(2).id, "c");
  EXPECT_NE(testing::ErrorOf([&] { MakeDataset(options, "train"); }).find("/train"),
            std::string::npos);
  options.root.clear();
  EXPECT_NE(testing::ErrorOf([&] { MakeDataset(options, "val"); }).find("data.root"),
            std::string::npos);
}

// One bad member at a time: the message names the file and the key.
TEST(FeaturePairs, EveryKeyIsChecked) {
  std::mt19937_64 rng(testing::TestSeed());
  const std::string dir = testing::TempDir(), good = dir + "/good.npz", bad = dir + "/bad.npz";
  WriteFeaturePair(good, RandomPair(&rng, 7, 7, 4, true));
  const NpzArrays base = ReadNpz(good);
  const auto f32 = [](std::vector<int64_t> shape, std::vector<float> v) {
    return testing::MakeArray(NpyType::kFloat32, std::move(shape), v);
  };
  const auto f64 = [](std::vector<int64_t> shape, std::vector<double> v) {
    return testing::MakeArray(NpyType::kFloat64, std::move(shape), v);
  };
  std::vector<double> rotated_T = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 2, 0, 0, 0, 0, 1};
  std::vector<double> last_row_T = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 1};
  std::vector<float> nan_keypoints(14, 1.0f);
  nan_keypoints[3] = std::nanf("");
  struct Case {
    std::string key;
    NpyArray value;  // empty shape: the key is removed
    std::string message;
  };
  const std::vector<Case> cases = {
      {"keypoints0", {}, "missing array 'keypoints0'"},
      {"keypoints0", testing::MakeArray(NpyType::kInt32, {7, 2}, std::vector<int32_t>(14, 1)),
       "'keypoints0' must be float32 or float64, got int32"},
      {"keypoints1", f32({7, 3}, std::vector<float>(21, 1)), "'keypoints1'"},
      {"keypoints0", f32({7, 2}, nan_keypoints), "'keypoints0' contains NaN or infinite values"},
      {"descriptors1", f32({6, 4}, std::vector<float>(24, 1)),
       "'descriptors1' has 6 rows but 'keypoints1' has 7"},
      {"descriptors1", f32({7, 5}, std::vector<float>(35, 1)),
       "'descriptors1' are 5-d, 'descriptors0' 4-d"},
      {"intrinsics0", f64({3, 3}, {500, 0, 100, 0, -500, 100, 0, 0, 1}), "'intrinsics0'"},
      {"intrinsics1", f64({2, 3}, std::vector<double>(6, 1)), "'intrinsics1'"},
      {"image_size1", f64({2}, {320.5, 240}), "'image_size1' must be a positive whole"},
      {"image_size0", {}, "missing array 'image_size0'"},
      {"T_0to1", f64({4, 4}, rotated_T), "'T_0to1': not a rotation matrix"},
      {"T_0to1", f64({4, 4}, last_row_T), "'T_0to1' last row must be (0, 0, 0, 1)"},
      {"bbox0", f64({4}, {50, 20, 10, 180}), "'bbox0' must be (x0, y0, x1, y1)"},
  };
  for (const Case& c : cases) {
    NpzArrays arrays = base;
    if (c.value.shape.empty()) {
      arrays.erase(c.key);
    } else {
      arrays[c.key] = c.value;
    }
    WriteNpz(bad, arrays);
    const std::string error = testing::ErrorOf([&] { ReadFeaturePair(bad); });
    EXPECT_EQ(error.rfind(bad, 0), 0u) << c.key << ": " << error;
    EXPECT_NE(error.find(c.message), std::string::npos) << c.key << ": " << error;
  }
}

}  // namespace
}  // namespace srpose
