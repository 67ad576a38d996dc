// A detector and a dataset registered in this file alone (no other edit) are a detector of
// the config, `srpose detect` and `srpose bench`, and a dataset of the config, `srpose data`,
// `srpose eval` and `srpose bench --what loader`: the tables in features/registry.h and
// datasets/registry.h are the one place their names come from.
#include "srpose/features/registry.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "srpose/cli/commands.h"
#include "srpose/core/config.h"
#include "srpose/core/error.h"
#include "srpose/core/npz.h"
#include "srpose/datasets/registry.h"
#include "srpose/datasets/synthetic/synthetic.h"
#include "testing/dataset_fixtures.h"
#include "testing/testing.h"

namespace srpose {
namespace {

constexpr int kGridDim = 32;

// Keypoints on a regular grid (every 16 pixels inside the border), scores falling along it,
// descriptor i the unit vector i mod 32: a detector whose output is known exactly.
class GridDetector : public Detector {
 public:
  explicit GridDetector(DetectorOptions options) : options_(std::move(options)) {}
  std::vector<Features> Detect(const std::vector<cv::Mat>& images) const override {
    std::vector<Features> out;
    for (size_t i = 0; i < images.size(); ++i) {
      features::CheckImage(images[i], "image " + std::to_string(i));
      std::vector<float> xy;
      for (int y = 16; y < images[i].rows - 8; y += 16) {
        for (int x = 16; x < images[i].cols - 8; x += 16) xy.insert(xy.end(), {float(x), float(y)});
      }
      const int64_t n = std::min<int64_t>(xy.size() / 2, options_.max_keypoints);
      Features f;
      f.keypoints = torch::tensor(xy).view({-1, 2}).slice(0, 0, n).clone();
      f.scores = 1 - torch::arange(n, torch::kFloat32) / (n + 1);
      f.descriptors = torch::eye(kGridDim).repeat({n / kGridDim + 1, 1}).slice(0, 0, n).clone();
      f.width = images[i].cols, f.height = images[i].rows;
      out.push_back(f);
    }
    return out;
  }
  int descriptor_dim() const override { return kGridDim; }
  std::string name() const override { return "grid"; }
  std::string fingerprint() const override { return options_.Fingerprint(); }

 private:
  DetectorOptions options_;
};

const bool registered = RegisterDetector(
    {"grid", "a test detector: keypoints on a 16-pixel grid",
     [](const DetectorOptions&) { return kGridDim; }, false, false,
     [](const DetectorOptions& o, const TensorMap&) { return std::make_unique<GridDetector>(o); },
     [](const DetectorOptions&, int w, int h, int64_t) { return double(w) * h; }, nullptr,
     nullptr});

// "toy": the synthetic renderer's scene pairs under another name, scored as pose AUC and
// reported as "toy-scenes".
const bool toy_registered =
    RegisterDataset({"toy", "a test dataset: rendered scene pairs", PairContent::kImages, false,
                     [](const DataOptions& o, const std::string& split) {
                       return MakeSyntheticDataset(o.synthetic, split);
                     },
                     [](const DataOptions&) { return std::string("pose-auc"); },
                     [](const DataOptions&) { return std::string("toy-scenes"); }});

// Runs a subcommand in this process (where "grid" is registered), its stdout captured.
int RunHere(int (*command)(int, char**), std::vector<std::string> argv, std::string* out) {
  std::vector<char*> pointers;
  for (auto& arg : argv) pointers.push_back(arg.data());
  ::testing::internal::CaptureStdout();
  int status = -1;
  try {
    status = command(static_cast<int>(pointers.size()), pointers.data());
  } catch (...) {
    *out = ::testing::internal::GetCapturedStdout();
    throw;
  }
  *out = ::testing::internal::GetCapturedStdout();
  return status;
}

TEST(DetectorRegistry, RegisteredDetectorIsInTheTableAndTheOptions) {
  ASSERT_TRUE(registered);
  const auto names = DetectorNames();
  ASSERT_EQ(names.size(), 6u);
  EXPECT_EQ(std::vector<std::string>(names.begin(), names.end() - 1),
            (std::vector<std::string>{"superpoint", "sift", "orb", "disk", "aliked"}));
  EXPECT_EQ(names.back(), "grid");
  EXPECT_EQ(DetectorNameList(), "superpoint, sift, orb, disk, aliked or grid");
  DetectorOptions options;
  options.name = "grid";
  EXPECT_NO_THROW(options.Check());
  EXPECT_EQ(options.DescriptorDim(), kGridDim);
  EXPECT_FALSE(options.HasWeights());
  EXPECT_FALSE(HasBf16("grid"));
  options.precision = "bf16";
  try {
    options.Check();
    FAIL() << "bf16 grid accepted";
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(),
                 "precision: bf16 is for superpoint and disk (grid runs in fp32) (got bf16)");
  }
  // The built-in entries keep their widths and properties.
  for (const auto& [name, dim] : std::vector<std::pair<std::string, int>>{
           {"superpoint", 256}, {"sift", 128}, {"orb", 256}, {"disk", 128}, {"aliked", 128}}) {
    options = DetectorOptions();
    options.name = name;
    EXPECT_EQ(options.DescriptorDim(), dim) << name;
    EXPECT_EQ(options.HasWeights(), name != "sift" && name != "orb") << name;
    EXPECT_EQ(HasBf16(name), name == "superpoint" || name == "disk") << name;
  }
  options.aliked_model = "aliked-t16";
  EXPECT_EQ(options.DescriptorDim(), 64);
}

TEST(DetectorRegistry, UnknownNamesAndLateOrDuplicateEntriesAreRefused) {
  DetectorOptions options;
  options.name = "surf";
  try {
    options.Check();
    FAIL() << "surf accepted";
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(),
                 "name: unknown detector 'surf' (superpoint, sift, orb, disk, aliked or grid)");
  }
  DetectorSpec late = Detectors().front();
  late.name = "late";
  EXPECT_THROW(RegisterDetector(late), Error);  // the table was read: sealed
  EXPECT_EQ(FindDetector("late"), nullptr);
  EXPECT_EQ(FindDetector("surf"), nullptr);
}

TEST(DetectorRegistry, SrposeDetectRunsTheRegisteredDetector) {
  const std::string dir = testing::TempDir();
  const std::string image = dir + "/gray.png", npz = dir + "/grid.npz";
  cv::Mat gray(96, 128, CV_8UC1);
  cv::randu(gray, 0, 255);
  ASSERT_TRUE(cv::imwrite(image, gray));
  std::string out;
  ASSERT_EQ(RunHere(cli::RunDetect,
                    {"srpose", "detect", "--detector", "grid", "--resize", "none",
                     "--max-keypoints", "30", "--image", image, "--out", npz},
                    &out),
            0);
  EXPECT_NE(out.find("30 keypoints (grid, 32-d) on 128x96"), std::string::npos) << out;
  const NpzArrays arrays = ReadNpz(npz);
  const auto keypoints = ToTensor(Member(arrays, "keypoints", npz), "keypoints");
  const auto descriptors = ToTensor(Member(arrays, "descriptors", npz), "descriptors");
  ASSERT_EQ(keypoints.sizes(), (std::vector<int64_t>{30, 2}));
  EXPECT_EQ(descriptors.sizes(), (std::vector<int64_t>{30, kGridDim}));
  // Row-major grid of 7 columns (x = 16 ... 112): keypoint 8 is (32, 32).
  EXPECT_EQ(keypoints[8][0].item<float>(), 32.f);
  EXPECT_EQ(keypoints[8][1].item<float>(), 32.f);
  EXPECT_THROW(
      RunHere(cli::RunDetect,
              {"srpose", "detect", "--detector", "surf", "--image", image, "--out", npz}, &out),
      UsageError);
}

TEST(DetectorRegistry, SrposeConfigAcceptsTheRegisteredName) {
  std::string out;
  ASSERT_EQ(RunHere(cli::RunConfig, {"srpose", "config", "--set", "detector.name=grid"}, &out), 0);
  EXPECT_NE(out.find("name: grid"), std::string::npos) << out;
  try {
    RunHere(cli::RunConfig, {"srpose", "config", "--set", "detector.name=surf"}, &out);
    FAIL() << "detector.name=surf accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("grid"), std::string::npos) << e.what();
  }
}

TEST(DetectorRegistry, SrposeBenchHasAKindForTheRegisteredDetector) {
  std::string out;
  ASSERT_EQ(RunHere(cli::RunBench,
                    {"srpose", "bench", "--what", "grid", "--runs", "2", "--warmup", "0",
                     "--keypoints", "64", "--json"},
                    &out),
            0);
  const auto j = nlohmann::json::parse(out);
  EXPECT_EQ(j["what"], "grid");
  EXPECT_EQ(j["runs"], 2);
  EXPECT_GT(j["images_per_s"].get<double>(), 0);
  EXPECT_DOUBLE_EQ(j["gflop"].get<double>(), 640.0 * 480 / 1e9);  // the entry's flops
  EXPECT_FALSE(j.contains("model"));                              // no variant
  try {
    RunHere(cli::RunBench, {"srpose", "bench", "--what", "surf"}, &out);
    FAIL() << "--what surf accepted";
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("aliked, grid, pair"), std::string::npos) << e.what();
  }
}

TEST(DatasetRegistry, RegisteredDatasetIsInTheTableAndTheConfig) {
  ASSERT_TRUE(toy_registered);
  const auto names = DatasetNames();
  EXPECT_EQ(names.front(), "synthetic");
  EXPECT_EQ(names.back(), "toy");
  DataOptions data;
  data.name = "toy";
  EXPECT_TRUE(data.HasImages());
  EXPECT_EQ(BenchmarkOf(data), "pose-auc");
  EXPECT_EQ(ReportNameOf(data), "toy-scenes");
  // The built-in entries keep the benchmarks eval used to work out from the names.
  for (const auto& [name, task, benchmark] :
       std::vector<std::tuple<std::string, std::string, std::string>>{
           {"scannet", "scene", "pose-auc"},
           {"matterport", "scene", "matterport"},
           {"linemod", "scene", "object"},
           {"ho3d", "scene", "object"},
           {"mapfree", "scene", "mapfree"},
           {"synthetic", "scene", "synthetic"},
           {"synthetic", "object", "synthetic-object"},
           {"synthetic", "mapfree", "synthetic-mapfree"},
           {"features", "scene", "pose-auc"}}) {
    data.name = name;
    data.synthetic.task = task;
    EXPECT_EQ(BenchmarkOf(data), benchmark) << name << " " << task;
  }
  data.name = "features";
  EXPECT_FALSE(data.HasImages());
  data.name = "synthetic_keypoints";
  EXPECT_FALSE(data.HasImages());
  EXPECT_NE(testing::ErrorOf([&] { MakeDataset(data, "train"); }).find("feature source"),
            std::string::npos);
  std::string out;
  ASSERT_EQ(RunHere(cli::RunConfig, {"srpose", "config", "--set", "data.name=toy"}, &out), 0);
  EXPECT_NE(out.find("name: toy"), std::string::npos) << out;
  try {
    RunHere(cli::RunConfig, {"srpose", "config", "--set", "data.name=nope"}, &out);
    FAIL() << "data.name=nope accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("toy"), std::string::npos) << e.what();
  }
}

TEST(DatasetRegistry, SrposeDataAndEvalReadTheRegisteredDataset) {
  const std::string dir = testing::TempDir();
  std::string out;
  ASSERT_EQ(
      RunHere(cli::RunData,
              {"srpose", "data", "--set", "data.name=toy", "--set", "data.synthetic.test_pairs=3",
               "--split", "test", "--out", dir + "/pairs.jsonl"},
              &out),
      0);
  std::ifstream listing(dir + "/pairs.jsonl");
  int lines = 0;
  for (std::string line; std::getline(listing, line);) ++lines;
  EXPECT_EQ(lines, 3);
  ASSERT_EQ(RunHere(cli::RunEval,
                    {"srpose", "eval", "--method", "sift-ransac", "--set", "data.name=toy", "--set",
                     "data.synthetic.test_pairs=2", "--no-progress", "--warmup", "0", "--out",
                     dir + "/eval"},
                    &out),
            0);
  std::ifstream summary(dir + "/eval/summary.json");
  const auto j = nlohmann::json::parse(summary);
  EXPECT_EQ(j["dataset"], "toy-scenes");
  EXPECT_EQ(j["benchmark"], "pose-auc");
}

TEST(DatasetRegistry, SrposeBenchLoadsTheRegisteredDataset) {
  std::string out;
  ASSERT_EQ(RunHere(cli::RunBench,
                    {"srpose", "bench", "--what", "loader", "--set", "data.name=toy", "--runs", "1",
                     "--warmup", "0", "--batch", "2", "--workers", "1", "--json"},
                    &out),
            0);
  const auto j = nlohmann::json::parse(out);
  EXPECT_EQ(j["data"], "toy");
  EXPECT_GT(j["pairs_per_s"].get<double>(), 0);
}

}  // namespace
}  // namespace srpose
