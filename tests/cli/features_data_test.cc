// `srpose data --export-features` and `data.name: features`: an export of a Matterport
// fixture, trained on and evaluated, gives the numbers of training and evaluating the fixture
// itself with the same detector; a stopped export resumes; bad pair files stop with one line.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>

#include "srpose/datasets/feature_pairs.h"
#include "srpose/eval/results.h"
#include "srpose/model/checkpoint.h"
#include "testing/dataset_fixtures.h"
#include "testing/testing.h"

namespace srpose {
namespace {

namespace fs = std::filesystem;

// SIFT on the fixture's 640x480 images, a tiny model, pairs in order.
std::string Common(const std::string& dir) {
  return " --set detector.name=sift detector.max_keypoints=48 cache_dir=" + dir +
         "/cache model.n_layers=1 model.num_heads=2 model.d_model=16 trainer.batch_size=2 "
         "trainer.epochs=2 trainer.workers=1 trainer.log_every=1 trainer.shuffle=false "
         "eval.max_keypoints=0 eval.warmup=0";
}

std::string Srpose(const std::string& command, int expect = 0) {
  std::string out;
  EXPECT_EQ(testing::RunCommand(testing::SrposeBinary() + " " + command, &out), expect) << out;
  return out;
}

// metrics.csv without its pairs/s column (a timing).
std::string MetricsWithoutTimes(const std::string& path) {
  std::istringstream in(testing::ReadText(path));
  std::string line, out;
  int column = -1;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream row(line);
    for (std::string c; std::getline(row, c, ',');) cells.push_back(c);
    if (column < 0)
      column =
          static_cast<int>(std::find(cells.begin(), cells.end(), "pairs_per_s") - cells.begin());
    if (column < static_cast<int>(cells.size())) cells.erase(cells.begin() + column);
    for (const auto& c : cells) out += c + ",";
    out += "\n";
  }
  return out;
}

TEST(FeaturesData, ExportTrainsAndEvaluatesLikeTheDatasetItself) {
  const std::string dir = testing::TempDir();
  const std::string root = testing::WriteMatterportPairs(dir, 6);
  const std::string direct =
      Common(dir) + " data.name=matterport data.augment=false data.root=" + root;
  const std::string exported = dir + "/exported";
  for (const char* split : {"train", "val"}) {
    Srpose("data --no-progress --split " + std::string(split) + " --export-features " + exported +
           direct);
  }
  ASSERT_TRUE(fs::exists(exported + "/train/000005.npz"));
  ASSERT_FALSE(fs::exists(exported + "/train/000006.npz"));
  const std::string features = Common(dir) + " data.name=features data.root=" + exported;

  Srpose("train --no-progress --threads 1 --out " + dir + "/direct" + direct);
  Srpose("train --no-progress --threads 1 --out " + dir + "/features" + features);
  EXPECT_EQ(MetricsWithoutTimes(dir + "/direct/metrics.csv"),
            MetricsWithoutTimes(dir + "/features/metrics.csv"));
  const Checkpoint a = LoadCheckpoint(dir + "/direct/last.ckpt");
  const Checkpoint b = LoadCheckpoint(dir + "/features/last.ckpt");
  ASSERT_EQ(a.model_state.size(), b.model_state.size());
  for (const auto& [key, tensor] : a.model_state) {
    EXPECT_TRUE(torch::equal(tensor, b.model_state.at(key))) << key;
  }
  EXPECT_EQ(b.features, "sift");  // the extractor that made the features

  const std::string eval =
      "eval --no-progress --threads 1 --split val --method srpose,sift-ransac "
      "--checkpoint " +
      dir + "/direct/last.ckpt --out ";
  Srpose(eval + dir + "/eval_direct" + direct);
  Srpose(eval + dir + "/eval_features" + features + " eval.benchmark=matterport");
  const auto want = eval::ReadResultsJsonl(dir + "/eval_direct/results.jsonl");
  const auto got = eval::ReadResultsJsonl(dir + "/eval_features/results.jsonl");
  ASSERT_EQ(want.size(), 12u);
  ASSERT_EQ(got.size(), want.size());
  for (size_t i = 0; i < want.size(); ++i) {
    SCOPED_TRACE(want[i].method + " " + want[i].id);
    EXPECT_EQ(got[i].method, want[i].method);
    EXPECT_EQ(got[i].failed, want[i].failed);
    EXPECT_EQ(got[i].keypoints0, want[i].keypoints0);
    EXPECT_EQ(got[i].matches, want[i].matches);
    EXPECT_EQ(got[i].inliers, want[i].inliers);
    EXPECT_EQ(got[i].gt.R, want[i].gt.R);
    EXPECT_TRUE(got[i].pose.R.isApprox(want[i].pose.R, 1e-12) || got[i].failed);
    EXPECT_DOUBLE_EQ(got[i].err_rot_deg, want[i].err_rot_deg);
    EXPECT_DOUBLE_EQ(got[i].err_t_deg, want[i].err_t_deg);
  }
  const auto summary = [](const std::string& path) {
    auto j = nlohmann::json::parse(testing::ReadText(path));
    for (auto& row : j["rows"]) row.erase("times_ms");
    return j["rows"];
  };
  EXPECT_EQ(summary(dir + "/eval_direct/summary.json"),
            summary(dir + "/eval_features/summary.json"));
}

TEST(FeaturesData, AStoppedExportResumesAndBadFilesStopWithOneLine) {
  const std::string dir = testing::TempDir();
  const std::string root = testing::WriteMatterportPairs(dir, 4);
  const std::string config =
      Common(dir) + " data.name=matterport data.augment=false data.root=" + root;
  const std::string out = dir + "/exported";
  Srpose("data --no-progress --split train --limit 2 --export-features " + out + config);
  const std::string first = testing::ReadText(out + "/train/000000.npz");
  const std::string log = Srpose("data --split train --export-features " + out + config);
  EXPECT_NE(log.find("2 pair files written, 2 already there"), std::string::npos) << log;
  EXPECT_EQ(testing::ReadText(out + "/train/000000.npz"), first);
  EXPECT_NE(log.find("export train"), std::string::npos) << "no progress bar: " << log;

  NpzArrays bad = ReadNpz(out + "/train/000001.npz");
  bad.erase("T_0to1");
  WriteNpz(out + "/train/000001.npz", bad);
  const std::string error = Srpose("train --no-progress --threads 1 --out " + dir + "/run" +
                                       Common(dir) + " data.name=features data.root=" + out,
                                   1);
  EXPECT_NE(error.find("srpose: error: " + out + "/train/000001.npz: missing array 'T_0to1'"),
            std::string::npos)
      << error;
  const std::string listed = Srpose(
      "data --split train --check" + Common(dir) + " data.name=features data.root=" + out, 1);
  EXPECT_NE(listed.find("000001.npz: missing array 'T_0to1'"), std::string::npos) << listed;
}

}  // namespace
}  // namespace srpose
