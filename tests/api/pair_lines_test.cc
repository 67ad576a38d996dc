// The JSON-lines pair format (api/pair_lines.h): lines read into requests, bad lines
// refused or skipped naming FILE:LINE, pose lines written with their fields.
#include "srpose/api/pair_lines.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "srpose/api/public_types.h"
#include "srpose/core/error.h"
#include "testing/testing.h"

namespace srpose {
namespace {

std::string WritePairs(const std::string& name, const std::string& body) {
  const std::string path = (std::filesystem::path(testing::TempDir()) / name).string();
  std::ofstream(path) << body;
  return path;
}

TEST(PairLines, ReadsRequestsWithBothIntrinsicFormsBoxesIdsAndTheRoot) {
  const std::string file =
      WritePairs("pairs_good.jsonl",
                 R"({"image0": "a.jpg", "image1": "/abs/b.jpg", "K0": [500, 510, 320, 240],)"
                 R"( "K1": [[400, 0, 300], [0, 401, 200], [0, 0, 1]], "id": "first", "extra": 3})"
                 "\n\n"
                 R"({"image0": "c.jpg", "image1": "d.jpg", "K0": [1, 2, 3, 4], "K1": [5, 6, 7, 8],)"
                 R"( "bbox0": [10, 20, 30, 40]})"
                 "\n");
  const PairLines pairs = ReadPairLines(file, "/data", false);
  ASSERT_EQ(pairs.lines.size(), 2u);
  EXPECT_TRUE(pairs.skipped.empty());
  const PairLine& a = pairs.lines[0];
  EXPECT_EQ(a.line, 1u);
  EXPECT_EQ(a.id, "first");
  EXPECT_EQ(a.request.name, file + ":1");
  EXPECT_EQ(a.request.image0, "/data/a.jpg");
  EXPECT_EQ(a.request.image1, "/abs/b.jpg");  // absolute paths stay as written
  EXPECT_EQ(a.request.K0(0, 0), 500);
  EXPECT_EQ(a.request.K0(1, 1), 510);
  EXPECT_EQ(a.request.K0(0, 2), 320);
  EXPECT_EQ(a.request.K0(1, 2), 240);
  EXPECT_EQ(a.request.K1(1, 1), 401);
  EXPECT_FALSE(a.request.box0.has_value());
  const PairLine& b = pairs.lines[1];
  EXPECT_EQ(b.line, 3u);  // the blank line counts
  EXPECT_EQ(b.id, 3);     // no id: the line number
  ASSERT_TRUE(b.request.box0.has_value());
  EXPECT_EQ(b.request.box0->x1, 30);
}

TEST(PairLines, ABadLineIsRefusedOrSkippedNamingItsFileAndLine) {
  const std::string file =
      WritePairs("pairs_bad.jsonl",
                 R"({"image0": "a.jpg", "image1": "b.jpg", "K0": [1, 2, 3, 4], "K1": [1, 2, 3, 4]})"
                 "\n"
                 R"({"image0": "a.jpg", "image1": "b.jpg", "K0": [1, 2, 3], "K1": [1, 2, 3, 4]})"
                 "\n"
                 "not json\n");
  try {
    ReadPairLines(file, "", false);
    FAIL() << "a bad line was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()),
              file + ":2: K0: expected a 3x3 array of numbers or [fx, fy, cx, cy]");
  }
  const PairLines pairs = ReadPairLines(file, "", true);
  ASSERT_EQ(pairs.lines.size(), 1u);
  ASSERT_EQ(pairs.skipped.size(), 2u);
  EXPECT_EQ(pairs.skipped[0]["line"], 2);
  EXPECT_EQ(pairs.skipped[0]["refused"], true);
  EXPECT_EQ(pairs.skipped[1]["reason"], file + ":3: not a JSON object");
  EXPECT_THROW(ReadPairLines(WritePairs("pairs_empty.jsonl", "\n \n"), "", true), Error);
  EXPECT_THROW(ReadPairLines(file + ".missing", "", false), Error);
}

TEST(PairLines, APoseLineCarriesThePoseCountsAndTimes) {
  PairLine pair;
  pair.line = 4;
  pair.id = "x";
  pair.request.image0 = "a.jpg", pair.request.image1 = "b.jpg";
  PoseResult r;
  r.valid = true;
  geometry::Pose T;
  T.R << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  T.t << 0.5, -1, 2;
  SetPose(T, &r);
  r.num_keypoints0 = 10, r.num_keypoints1 = 12, r.num_used0 = 9, r.detect_ms = 3;
  const auto line = PoseLineJson(pair, r);
  EXPECT_EQ(line["line"], 4);
  EXPECT_EQ(line["id"], "x");
  EXPECT_EQ(line["rotation"][0][1], -1);
  EXPECT_EQ(line["translation"][2], 2);
  EXPECT_EQ(line["num_used0"], 9);
  EXPECT_EQ(line["detect_ms"], 3);
  EXPECT_FALSE(line.contains("reason"));
  r.valid = false, r.refused = true, r.reason = "unreadable";
  const auto refused = PoseLineJson(pair, r);
  EXPECT_EQ(refused["reason"], "unreadable");
  EXPECT_FALSE(refused.contains("rotation"));
}

}  // namespace
}  // namespace srpose
