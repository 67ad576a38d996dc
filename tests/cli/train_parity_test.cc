// Training parity with the released code (tests/data/train_parity, made by
// scripts/make_reference_fixtures.py --train-parity from frickyinn/SRPose's RelPose, its
// loss lines, torch's AdamW and OneCycleLR stepped once per epoch): `srpose train --init` on
// the same pairs (data.name features, in order, a short last batch) from the same weights
// logs every step's loss terms within 1e-5 relative of the released ones and ends on the
// released weights. fp32, one thread, scene and object tasks, through the CLI.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cctype>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "srpose/model/checkpoint.h"
#include "testing/dataset_fixtures.h"
#include "testing/testing.h"

namespace srpose {
namespace {

using Table = std::vector<std::map<std::string, std::string>>;

// A CSV file as rows of column -> cell.
Table ReadCsv(const std::string& path) {
  std::istringstream in(testing::ReadText(path));
  std::vector<std::string> header;
  Table rows;
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> cells;
    std::stringstream row(line);
    for (std::string c; std::getline(row, c, ',');) cells.push_back(c);
    if (header.empty()) {
      header = cells;
      continue;
    }
    std::map<std::string, std::string> r;
    for (size_t i = 0; i < header.size(); ++i) r[header[i]] = i < cells.size() ? cells[i] : "";
    rows.push_back(r);
  }
  return rows;
}

std::string Convert(const std::string& released, const std::string& out) {
  std::string log;
  EXPECT_EQ(
      testing::RunCommand("/usr/bin/python3 " + testing::SourceDir() +
                              "/scripts/convert_official_checkpoint.py " + released + " " + out,
                          &log),
      0)
      << log;
  return out;
}

// The released recipe (recipe.json) as srpose settings, from the one mapping of them
// (scripts/train_parity.py flags, which gpu_check.sh uses too).
std::string RecipeFlags(const std::string& fixture) {
  std::string flags;
  EXPECT_EQ(testing::RunCommand("/usr/bin/python3 " + testing::SourceDir() +
                                    "/scripts/train_parity.py flags " + fixture,
                                &flags),
            0)
      << flags;
  while (!flags.empty() && std::isspace(static_cast<unsigned char>(flags.back()))) flags.pop_back();
  return " " + flags;
}

class TrainParity : public ::testing::TestWithParam<std::string> {};

TEST_P(TrainParity, EveryStepAndEveryWeightFollowTheReleasedTraining) {
  const std::string fixture = testing::DataPath("train_parity/" + GetParam());
  const auto recipe = nlohmann::json::parse(testing::ReadText(fixture + "/recipe.json"));
  ASSERT_FALSE(recipe["three_phase"].get<bool>());
  ASSERT_FALSE(recipe["amsgrad"].get<bool>());
  const std::string dir = testing::TempDir();
  const std::string init = Convert(fixture + "/init.ckpt", dir + "/init.ckpt");
  const std::string final_weights = Convert(fixture + "/final.ckpt", dir + "/final.ckpt");
  std::string out;
  ASSERT_EQ(testing::RunCommand(testing::SrposeBinary() + " train --no-progress --threads " +
                                    std::to_string(recipe["threads"].get<int>()) + " --init " +
                                    init + " --out " + dir + "/run" + RecipeFlags(fixture),
                                &out),
            0)
      << out;

  Table ours;
  for (const auto& row : ReadCsv(dir + "/run/metrics.csv")) {
    if (row.at("phase") == "train") ours.push_back(row);
  }
  const Table released = ReadCsv(fixture + "/released_steps.csv");
  ASSERT_EQ(ours.size(), released.size());
  ASSERT_EQ(released.size(), recipe["steps"].get<size_t>());
  const std::vector<std::pair<std::string, std::string>> terms = {
      {"loss", "loss"},
      {"loss_rotation_angle", "loss_r"},
      {"loss_translation_angle", "loss_ta"},
      {"loss_translation", "loss_t"},
      {"loss_translation_direction", "loss_tn"},
      {"lr", "lr"}};
  double worst = 0;
  for (size_t step = 0; step < released.size(); ++step) {
    for (const auto& [mine, theirs] : terms) {
      const double a = std::stod(ours[step].at(mine)), b = std::stod(released[step].at(theirs));
      const double relative = std::abs(a - b) / std::abs(b);
      worst = std::max(worst, relative);
      EXPECT_LE(relative, 1e-5) << "step " << step << " " << mine << ": " << a << " vs " << b;
    }
  }
  // Every weight within 1e-5 of the released one (they move by up to 3e-3), but for the key
  // part of each self-attention bias: a key bias shifts every score of a query row alike,
  // which the softmax ignores, so its gradient is zero in exact arithmetic and AdamW (which
  // divides by the gradient's own scale) moves it by float32 rounding noise, in both codes
  // alike; those two noise walks can part by up to the AdamW step budget, 2 x sum of lr.
  double lr_budget = 0;
  for (const auto& row : released) lr_budget += 2 * std::stod(row.at("lr"));
  const Checkpoint got = LoadCheckpoint(dir + "/run/last.ckpt");
  const Checkpoint want = LoadCheckpoint(final_weights);
  const Checkpoint start = LoadCheckpoint(init);
  ASSERT_EQ(got.model_state.size(), want.model_state.size());
  double max_weight_diff = 0, max_moved = 0, max_key_bias_diff = 0;
  for (const auto& [key, tensor] : want.model_state) {
    ASSERT_TRUE(got.model_state.count(key)) << key;
    auto diff = (got.model_state.at(key) - tensor).abs().to(torch::kFloat64);
    max_moved = std::max(max_moved, testing::MaxAbsDiff(tensor, start.model_state.at(key)));
    if (key.find("self_attn.Wqkv.bias") != std::string::npos) {
      // Interleaved per head: feature 3 j + c, c = q, k, v (src/srpose/model/srpose_model.cc).
      const auto key_part = diff.view({-1, 3}).select(1, 1);
      max_key_bias_diff = std::max(max_key_bias_diff, key_part.max().item<double>());
      EXPECT_LE(key_part.max().item<double>(), lr_budget) << key;
      diff.view({-1, 3}).select(1, 1).zero_();
    }
    max_weight_diff = std::max(max_weight_diff, diff.max().item<double>());
    EXPECT_LE(diff.max().item<double>(), 1e-5) << key;
  }
  std::printf(
      "%s: loss terms within %.2e relative over %zu steps; weights within %.2e (they "
      "moved up to %.2e), self-attention key biases within %.2e (budget %.2e)\n",
      GetParam().c_str(), worst, released.size(), max_weight_diff, max_moved, max_key_bias_diff,
      lr_budget);
  EXPECT_GT(max_moved, 100 * max_weight_diff) << "the weights did not move measurably";

  // Both runs' curves in one picture (the fixture's metrics.csv is the released run's).
  ASSERT_EQ(testing::RunCommand(testing::SrposeBinary() + " compare --curves " + dir +
                                    "/curves.png " + dir + "/run " + fixture,
                                &out),
            0)
      << out;
  const cv::Mat curves = cv::imread(dir + "/curves.png");
  EXPECT_EQ(curves.cols, 1600);
  EXPECT_EQ(curves.rows, 500);
}

INSTANTIATE_TEST_SUITE_P(Tasks, TrainParity, ::testing::Values("scene", "object"));

}  // namespace
}  // namespace srpose
