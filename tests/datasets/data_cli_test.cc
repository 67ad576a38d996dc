// `srpose data`: JSON lines listing and --check on a Matterport fixture.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "testing/testing.h"
#include "testing/dataset_fixtures.h"

namespace srpose {
namespace {

namespace fs = std::filesystem;

struct DataCli : ::testing::Test {
  std::string dir = testing::TempDir();  // TempDir() empties the folder: call it once
  std::string root = dir + "/mp3d";

  void SetUp() override {
    const std::string prefix = "/Pool1/users/jinlinyi/dataset/mp3d_rpnet_v4_sep20/";
    nlohmann::json data = nlohmann::json::array();
    for (const std::string house : {"houseA", "houseB"}) {
      data.push_back({{"0", {{"file_name", prefix + "rgb/" + house + "/0_0_0.png"}}},
                      {"1", {{"file_name", prefix + "rgb/" + house + "/0_0_1.png"}}},
                      {"rel_pose", {{"position", {1.0, 2.0, 3.0}}, {"rotation", {0, 0, 1, 0}}}}});
      testing::WriteImage(root + "/rgb/" + house + "/0_0_0.png", 64, 48);
      testing::WriteImage(root + "/rgb/" + house + "/0_0_1.png", 64, 48);
    }
    testing::WriteText(root + "/mp3d_planercnn_json/cached_set_test.json",
                       nlohmann::json{{"data", data}}.dump());
  }

  int Run(const std::string& flags, std::string* out) const {
    return testing::RunCommand(testing::SrposeBinary() + " data --set data.name=matterport" +
                                   " --set data.root=" + root + " " + flags,
                               out);
  }
};

TEST_F(DataCli, WritesOneJsonLinePerPair) {
  const std::string path = dir + "/pairs.jsonl";
  std::string out;
  ASSERT_EQ(Run("--split test --out " + path, &out), 0) << out;
  std::ifstream in(path);
  std::vector<nlohmann::json> rows;
  for (std::string line; std::getline(in, line);) rows.push_back(nlohmann::json::parse(line));
  ASSERT_EQ(rows.size(), 2u);
  const auto& r = rows[1];
  EXPECT_EQ(r["image0"], root + "/rgb/houseB/0_0_0.png");
  EXPECT_EQ(r["size1"], nlohmann::json({640, 480}));
  EXPECT_DOUBLE_EQ(r["K0"][0][0].get<double>(), 517.97);
  EXPECT_DOUBLE_EQ(r["K1"][1][2].get<double>(), 240);
  // q = (0, 0, 1, 0): 180 degrees about y; R = R_q^T = diag(-1, 1, -1), t = -R_q^T p.
  EXPECT_NEAR(r["rotation"][0][0].get<double>(), -1, 1e-6);
  EXPECT_NEAR(r["rotation"][1][1].get<double>(), 1, 1e-6);
  EXPECT_NEAR(r["translation"][0].get<double>(), 1, 1e-6);
  EXPECT_NEAR(r["translation"][1].get<double>(), -2, 1e-6);
  EXPECT_NEAR(r["translation"][2].get<double>(), 3, 1e-6);
  EXPECT_FALSE(r.contains("bbox0"));

  ASSERT_EQ(Run("--split test --limit 1 --out " + path, &out), 0) << out;
  std::ifstream again(path);
  EXPECT_EQ(std::count(std::istreambuf_iterator<char>(again), {}, '\n'), 1);
}

TEST_F(DataCli, CheckCountsPerSceneAndReportsMissingFiles) {
  std::string out;
  ASSERT_EQ(Run("--split test --check", &out), 0) << out;
  EXPECT_NE(out.find("houseA 1"), std::string::npos) << out;
  EXPECT_NE(out.find("houseB 1"), std::string::npos) << out;
  fs::remove(root + "/rgb/houseB/0_0_1.png");
  EXPECT_EQ(Run("--split test --check", &out), 1) << out;
  EXPECT_NE(out.find("houseB/0_0_1.png"), std::string::npos) << out;
  EXPECT_NE(out.find("not found"), std::string::npos) << out;
  EXPECT_EQ(Run("--split val --check", &out), 1) << out;
  EXPECT_NE(out.find("cached_set_val.json"), std::string::npos) << out;
  EXPECT_EQ(Run("--split test", &out), 2) << out;  // neither --out nor --check
}

}  // namespace
}  // namespace srpose
