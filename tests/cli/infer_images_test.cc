// `srpose infer --image0/--image1` and `srpose detect`: output, picture, timings, and one
// error line for every kind of bad input.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "srpose/core/npz.h"
#include "srpose/features/detector.h"
#include "srpose/srpose.h"
#include "testing/dataset_fixtures.h"
#include "testing/testing.h"

namespace srpose {
namespace {

class InferImages : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(testing::TempDir());
    std::string out;
    ASSERT_EQ(testing::ConvertParityCheckpoint(*dir_ + "/parity.ckpt", &out), 0) << out;
    const cv::Mat a = ReadImage(testing::DataPath("superpoint_small_input.png"));
    cv::Mat b;
    cv::warpAffine(a, b, cv::getRotationMatrix2D(cv::Point2f(150, 130), -3.0, 1.0), a.size(),
                   cv::INTER_LINEAR, cv::BORDER_REFLECT);
    cv::imwrite(Path("a.png"), a);
    cv::imwrite(Path("b.png"), b);
    cv::imwrite(Path("flat.png"), cv::Mat(240, 320, CV_8UC3, cv::Scalar(90, 90, 90)));
    cv::imwrite(Path("tiny.png"), cv::Mat(1, 1, CV_8UC1, cv::Scalar(5)));
    std::ofstream(Path("corrupt.png")) << "\x89PNG\r\n\x1a\n truncated";
  }
  static std::string Path(const std::string& name) { return *dir_ + "/" + name; }
  // Runs `srpose infer` on two images with K = 300,310,160,120, detecting at 320x240 (their
  // own size: fast on two cores), plus `extra` flags.
  static int Infer(const std::string& a, const std::string& b, const std::string& extra,
                   std::string* out) {
    return testing::RunCommand(testing::SrposeBinary() + " infer --checkpoint " +
                                   Path("parity.ckpt") + " --image0 " + a + " --image1 " + b +
                                   " --K0 300,310,160,120 --K1 300,310,160,120 --threads 2 "
                                   "--max-keypoints 512 --resize 320x240 " +
                                   extra,
                               out);
  }
  // Exit status `status` and one "srpose: error: ..." line containing `what`, as the last
  // line; no pose printed. For status 1 that line is all the output (a decoder's own
  // warnings are folded into it).
  static void ExpectOneErrorLine(int got, const std::string& out, int status,
                                 const std::string& what) {
    EXPECT_EQ(got, status) << out;
    const size_t at = out.find("srpose: error: ");
    ASSERT_NE(at, std::string::npos) << out;
    EXPECT_EQ(out.find("srpose: error: ", at + 1), std::string::npos) << out;
    const std::string line = out.substr(at, out.find('\n', at) - at);
    EXPECT_NE(line.find(what), std::string::npos) << out;
    EXPECT_EQ(out.find("poses"), std::string::npos) << out;
    EXPECT_EQ(out.find("R_0to1"), std::string::npos) << out;
    if (status == 1) {
      EXPECT_EQ(at, 0u) << out;
      EXPECT_EQ(out.substr(at), line + "\n") << out;
    }
  }
  static std::string* dir_;
};
std::string* InferImages::dir_ = nullptr;

TEST_F(InferImages, PrintsThePoseCountsAndTimingsAsTheApiComputesThem) {
  std::string out;
  const auto start = std::chrono::steady_clock::now();
  ASSERT_EQ(Infer(Path("a.png"), Path("b.png"), "--json", &out), 0) << out;
  const double wall_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  const auto json = nlohmann::json::parse(out.substr(out.find('{')));
  ASSERT_EQ(json["poses"].size(), 1u);
  EXPECT_TRUE(json["valid"].get<bool>());
  EXPECT_GT(json["num_keypoints0"].get<int>(), 100);
  EXPECT_LE(json["num_keypoints0"].get<int>(), 512);
  EXPECT_GE(json["detect_ms"].get<double>(), 0);
  EXPECT_GE(json["regress_ms"].get<double>(), 0);

  DetectorOptions options;
  options.max_keypoints = 512;
  options.resize = "320x240";
  const PoseEstimator estimator(Path("parity.ckpt"), options);
  const cv::Matx33d K = MakeK(300, 310, 160, 120);
  const PoseResult r = estimator.Estimate(ReadImage(Path("a.png")), K, ReadImage(Path("b.png")), K);
  ASSERT_TRUE(r.valid);
  EXPECT_EQ(json["num_keypoints0"].get<int>(), r.num_keypoints0);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j)
      EXPECT_NEAR(json["poses"][0]["rotation"][i][j].get<double>(), r.R_0to1(i, j), 1e-6);
    EXPECT_NEAR(json["poses"][0]["translation"][i].get<double>(), r.t_0to1[i], 1e-6);
  }
  std::printf(
      "timing: srpose infer on a 320x240 pair (detect at 320x240, 512 keypoints): "
      "process %.0f ms, detect_ms %.1f, regress_ms %.1f\n",
      wall_ms, json["detect_ms"].get<double>(), json["regress_ms"].get<double>());

  ASSERT_EQ(Infer(Path("a.png"), Path("b.png"), "", &out), 0) << out;
  EXPECT_NE(out.find("R_0to1"), std::string::npos) << out;
  EXPECT_NE(out.find("detect_ms"), std::string::npos) << out;
}

TEST_F(InferImages, VizWritesBothImagesSideBySide) {
  std::string out;
  ASSERT_EQ(Infer(Path("a.png"), Path("b.png"), "--viz " + Path("viz.png"), &out), 0) << out;
  const cv::Mat viz = cv::imread(Path("viz.png"), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(viz.empty());
  EXPECT_EQ(viz.cols, 640);
  EXPECT_EQ(viz.rows, 240);
  EXPECT_EQ(viz.channels(), 3);
}

TEST_F(InferImages, BadInputEndsWithOneClearLine) {
  std::string out;
  ExpectOneErrorLine(Infer(Path("none.png"), Path("b.png"), "", &out), out, 1,
                     "none.png: no such image file");
  ExpectOneErrorLine(Infer(Path("corrupt.png"), Path("b.png"), "", &out), out, 1,
                     "corrupt.png: cannot decode image");
  ExpectOneErrorLine(Infer(Path("tiny.png"), Path("b.png"), "", &out), out, 1,
                     "tiny.png: image is 1x1");
  ExpectOneErrorLine(Infer(Path("a.png"), Path("flat.png"), "", &out), out, 1,
                     "no keypoints in image 1");
  ExpectOneErrorLine(Infer(Path("a.png"), Path("b.png"), "--bbox 0,0,10,10", &out), out, 1,
                     "box0 given to a scene-task checkpoint");
  ExpectOneErrorLine(
      testing::RunCommand(testing::SrposeBinary() + " infer --checkpoint " + Path("parity.ckpt") +
                              " --image0 " + Path("a.png") + " --image1 " + Path("b.png") +
                              " --K0 0,300,160,120 --K1 300,310,160,120",
                          &out),
      out, 1, "K0 is singular");
  ExpectOneErrorLine(
      testing::RunCommand(testing::SrposeBinary() + " infer --checkpoint " + Path("parity.ckpt") +
                              " --image0 " + Path("a.png") + " --image1 " + Path("b.png") +
                              " --K0 300,310,160,120 --K1 300,nan,160,120",
                          &out),
      out, 1, "K1 contains NaN");
  ExpectOneErrorLine(
      testing::RunCommand(testing::SrposeBinary() + " infer --checkpoint " + Path("parity.ckpt") +
                              " --image0 " + Path("a.png") + " --image1 " + Path("b.png") +
                              " --K0 300,310,160 --K1 300,310,160,120",
                          &out),
      out, 2, "--K0 300,310,160: expected four comma-separated numbers");
}

std::vector<nlohmann::json> JsonLines(const std::string& path) {
  std::ifstream in(path);
  std::vector<nlohmann::json> rows;
  for (std::string line; std::getline(in, line);) rows.push_back(nlohmann::json::parse(line));
  return rows;
}

// "fx,fy,cx,cy" of a listing's 3x3 K.
std::string KFlag(const nlohmann::json& K) {
  return internal::Concat(K[0][0].get<double>(), ",", K[1][1].get<double>(), ",",
                          K[0][2].get<double>(), ",", K[1][2].get<double>());
}

// `srpose infer --pairs` on `srpose data`'s listing of a Matterport fixture: one pose line
// per input line, each as the single-pair call gives it, an image seen before not detected.
TEST_F(InferImages, PairsFromTheDataListingGiveEachPoseAsTheSinglePairCall) {
  const std::string root = testing::WriteMatterportPairs(*dir_, 2);
  const std::string listing = Path("pairs.jsonl"), poses = Path("poses.jsonl");
  std::string out;
  ASSERT_EQ(testing::RunCommand(testing::SrposeBinary() +
                                    " data --set data.name=matterport --set data.root=" + root +
                                    " --split val --out " + listing,
                                &out),
            0)
      << out;
  std::vector<nlohmann::json> rows = JsonLines(listing);
  ASSERT_EQ(rows.size(), 2u);
  nlohmann::json again = rows[0];  // pair 1 once more, K as fx, fy, cx, cy
  again["id"] = "again";
  again["K0"] = {again["K0"][0][0], again["K0"][1][1], again["K0"][0][2], again["K0"][1][2]};
  testing::WriteText(listing, testing::ReadText(listing) + again.dump() + "\n");
  ASSERT_EQ(
      testing::RunCommand(testing::SrposeBinary() + " infer --checkpoint " + Path("parity.ckpt") +
                              " --pairs " + listing + " --out " + poses +
                              " --threads 2 --max-keypoints 512 --resize 320x240 "
                              "--no-progress",
                          &out),
      0)
      << out;
  const std::vector<nlohmann::json> got = JsonLines(poses);
  ASSERT_EQ(got.size(), 3u) << out;
  for (size_t i = 0; i < got.size(); ++i) {
    EXPECT_EQ(got[i]["line"].get<size_t>(), i + 1);
    EXPECT_TRUE(got[i]["valid"].get<bool>()) << got[i].dump();
    EXPECT_GT(got[i]["num_keypoints0"].get<int>(), 100);
  }
  EXPECT_EQ(got[0]["id"], rows[0]["id"]);
  EXPECT_EQ(got[2]["id"], "again");
  EXPECT_GT(got[0]["detect_ms"].get<double>(), 0);
  EXPECT_EQ(got[2]["detect_ms"].get<double>(), 0);  // both images were pair 1's
  EXPECT_EQ(got[2]["decode_ms"].get<double>(), 0);
  EXPECT_EQ(got[2]["rotation"], got[0]["rotation"]);
  EXPECT_NE(out.find("wrote 3 poses to " + poses + ": 3 valid, 0 refused"), std::string::npos)
      << out;

  ASSERT_EQ(
      testing::RunCommand(testing::SrposeBinary() + " infer --checkpoint " + Path("parity.ckpt") +
                              " --image0 " + rows[1]["image0"].get<std::string>() + " --image1 " +
                              rows[1]["image1"].get<std::string>() + " --K0 " +
                              KFlag(rows[1]["K0"]) + " --K1 " + KFlag(rows[1]["K1"]) +
                              " --threads 2 --max-keypoints 512 --resize 320x240 --json",
                          &out),
      0)
      << out;
  const auto single = nlohmann::json::parse(out.substr(out.find('{')));
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      EXPECT_DOUBLE_EQ(got[1]["rotation"][i][j].get<double>(),
                       single["poses"][0]["rotation"][i][j].get<double>());
    }
    EXPECT_DOUBLE_EQ(got[1]["translation"][i].get<double>(),
                     single["poses"][0]["translation"][i].get<double>());
  }
}

TEST_F(InferImages, PairsBadLinesAreRefusedOrSkippedByLineNumber) {
  const std::string listing = Path("bad_pairs.jsonl"), poses = Path("bad_poses.jsonl");
  const std::string K = "[300, 310, 160, 120]";
  auto line = [&](const std::string& a, const std::string& b, const std::string& K1) {
    return "{\"image0\": \"" + a + "\", \"image1\": \"" + b + "\", \"K0\": " + K +
           ", \"K1\": " + K1 + "}\n";
  };
  testing::WriteText(listing, line(Path("a.png"), Path("b.png"), K) +
                                  "{\"image1\": \"b.png\", \"K0\": " + K + ", \"K1\": " + K +
                                  "}\n" + line(Path("none.png"), Path("b.png"), K) + "{oops\n\n" +
                                  line(Path("a.png"), Path("b.png"), "[0, 310, 160, 120]"));
  testing::WriteText(poses, "keep\n");
  const std::string infer = testing::SrposeBinary() + " infer --checkpoint " + Path("parity.ckpt") +
                            " --pairs " + listing + " --out " + poses +
                            " --threads 2 --max-keypoints 256 --resize 320x240 --no-progress";
  std::string out;
  ExpectOneErrorLine(testing::RunCommand(infer, &out), out, 1,
                     listing + ":2: image0 must be a non-empty file path");
  EXPECT_EQ(testing::ReadText(poses), "keep\n");  // a refused run writes nothing

  ASSERT_EQ(testing::RunCommand(infer + " --bad-lines skip", &out), 0) << out;
  const std::vector<nlohmann::json> got = JsonLines(poses);
  ASSERT_EQ(got.size(), 5u);  // the blank line 5 is not a pair
  const std::vector<std::pair<size_t, std::string>> refused = {
      {2, "image0 must be a non-empty file path"},
      {3, Path("none.png") + ": no such image file"},
      {4, "not a JSON object"},
      {6, "K1 is singular"}};
  EXPECT_TRUE(got[0]["valid"].get<bool>());
  for (size_t k = 0; k < refused.size(); ++k) {
    const auto& [n, what] = refused[k];
    const nlohmann::json& row = got[k + 1];
    EXPECT_EQ(row["line"].get<size_t>(), n);
    EXPECT_TRUE(row["refused"].get<bool>());
    const std::string prefix = listing + ":" + std::to_string(n) + ": ";
    EXPECT_EQ(row["reason"].get<std::string>().rfind(prefix + what, 0), 0u) << row.dump();
    EXPECT_NE(out.find(prefix + what), std::string::npos) << out;  // and on stderr
  }
  for (const std::string& flags :
       {std::string("--out x.jsonl --image0 a --image1 b --K0 1,1,1,1 --K1 1,1,1,1"),
        "--pairs " + listing + " --out " + poses + " --bad-lines maybe",
        "--pairs " + listing + " --features x.npz"}) {
    ExpectOneErrorLine(testing::RunCommand(testing::SrposeBinary() + " infer --checkpoint " +
                                               Path("parity.ckpt") + " " + flags,
                                           &out),
                       out, 2, "--");
  }
}

TEST_F(InferImages, DetectWritesTheThreeArraysAndRefusesBadFlags) {
  std::string out;
  ASSERT_EQ(
      testing::RunCommand(testing::SrposeBinary() + " detect --detector sift --image " +
                              Path("a.png") + " --max-keypoints 100 --out " + Path("sift.npz"),
                          &out),
      0)
      << out;
  const NpzArrays z = ReadNpz(Path("sift.npz"));
  EXPECT_EQ(z.size(), 3u);
  EXPECT_EQ(z.at("descriptors").shape[1], 128);
  EXPECT_LE(z.at("keypoints").shape[0], 100);
  ExpectOneErrorLine(testing::RunCommand(testing::SrposeBinary() + " detect --image " +
                                             Path("a.png") + " --resize 10 --checkpoint " +
                                             Path("parity.ckpt") + " --out " + Path("x.npz"),
                                         &out),
                     out, 2, "resize");
  ExpectOneErrorLine(testing::RunCommand(testing::SrposeBinary() + " detect --image " +
                                             Path("a.png") + " --out " + Path("x.npz"),
                                         &out),
                     out, 2, "superpoint needs --checkpoint (checkpoint= in Python)");
}

}  // namespace
}  // namespace srpose
