#include "srpose/eval/results.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <nlohmann/json.hpp>
#include <random>

#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/eval/evaluator.h"
#include "srpose/eval/report.h"
#include "srpose/metrics/statistics.h"
#include "testing/testing.h"

namespace srpose::eval {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kInf = std::numeric_limits<double>::infinity();

Eigen::Matrix3d Rz(double deg) {
  return Eigen::AngleAxisd(deg * kPi / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

PairSample Sample(int i) {
  PairSample s;
  s.id = "pair" + std::to_string(i);
  s.scene = "s0000" + std::to_string(i % 2);
  s.view1.image_path =
      "/data/mapfree/test/" + s.scene + "/seq1/frame_0000" + std::to_string(i) + ".jpg";
  s.view0.camera.width = s.view1.camera.width = 540;
  s.view0.camera.height = s.view1.camera.height = 720;
  s.view0.camera.K << 400, 0, 270, 0, 400, 360, 0, 0, 1;
  s.view1.camera.K = s.view0.camera.K;
  s.T_0to1.R = Rz(10 * i);
  s.T_0to1.t = Eigen::Vector3d(0.5, 0.1 * i, 0.2);
  return s;
}

// A dataset of in-memory samples (no images: the fake methods below need none).
class FakeDataset : public PairDataset {
 public:
  explicit FakeDataset(size_t n) : n_(n) {}
  size_t Size() const override { return n_; }
  PairSample Get(size_t i) const override { return Sample(static_cast<int>(i)); }

 private:
  size_t n_;
};

// Predicts the GT rotated by a known extra angle about z (i degrees for pair i); pair 3
// throws, as a failing detector would.
class FakeMethod : public Method {
 public:
  FakeMethod(std::string name, bool baseline) : name_(std::move(name)), baseline_(baseline) {}
  std::string name() const override { return name_; }
  bool is_baseline() const override { return baseline_; }
  PairResult Run(const PairSample& s, uint64_t, MethodTrace*) override {
    const int i = std::stoi(s.id.substr(4));
    SRPOSE_CHECK(i != 3, "no keypoints");
    PairResult r;
    r.method = name_, r.id = s.id, r.scene = s.scene, r.query_name = "seq1/x.jpg";
    r.pose.R = Rz(i) * s.T_0to1.R;
    r.pose.t = baseline_ ? s.T_0to1.t.normalized()
                         : Eigen::Vector3d(s.T_0to1.t + Eigen::Vector3d(0.01 * i, 0, 0));
    r.metric_translation = !baseline_;
    r.detect_ms = 1.0 + i, r.regress_ms = 2.0;
    return r;
  }

 private:
  std::string name_;
  bool baseline_;
};

TEST(ScorePair, ErrorsOnThePathsAndTheFailureRules) {
  const PairSample s = Sample(2);
  PairResult r;
  r.pose.R = Rz(12) * s.T_0to1.R;  // 12 degrees off
  r.pose.t = s.T_0to1.t;
  ScorePair(s, Benchmark::kPoseAuc, geometry::ErrorPath::kNumpy, false, &r);
  EXPECT_NEAR(r.err_rot_deg, 12.0, 1e-9);
  EXPECT_NEAR(r.err_t_deg, 0.0, 1e-5);
  EXPECT_NEAR(r.err_pose_deg, 12.0, 1e-9);
  EXPECT_NEAR(*r.err_t_m, 0.0, 1e-12);
  EXPECT_FALSE(r.vcre_px.has_value());
  // Failed SRPose pair: +inf; failed baseline on path (b): 180 on both errors.
  PairResult failed;
  ScorePair(s, Benchmark::kPoseAuc, geometry::ErrorPath::kLightning, false, &failed);
  EXPECT_EQ(failed.err_pose_deg, kInf);
  EXPECT_EQ(*failed.err_t_m, kInf);
  PairResult baseline;
  baseline.metric_translation = false;
  ScorePair(s, Benchmark::kPoseAuc, geometry::ErrorPath::kNumpy, true, &baseline);
  EXPECT_EQ(baseline.err_rot_deg, 180.0);
  EXPECT_EQ(baseline.err_t_deg, 180.0);
  EXPECT_FALSE(baseline.err_t_m.has_value());  // a direction has no metric error
}

TEST(ScorePair, MapFreeAndObjectMetricsApplyWhereTheyBelong) {
  PairSample s = Sample(1);
  PairResult r;
  r.pose.R = s.T_0to1.R;
  r.pose.t = s.T_0to1.t + Eigen::Vector3d(0, 0, 0.1);
  ScorePair(s, Benchmark::kMapFree, geometry::ErrorPath::kLightning, false, &r);
  ASSERT_TRUE(r.vcre_px && r.mapfree_t_m && r.mapfree_rot_deg && r.vcre_benchmark_px);
  // Camera centres c = -R^T t differ by R^T (0, 0, 0.1): 0.1 m.
  EXPECT_NEAR(*r.mapfree_t_m, 0.1, 1e-12);
  EXPECT_NEAR(*r.mapfree_rot_deg, 0.0, 1e-6);
  EXPECT_FALSE(r.add_m.has_value());
  s.object_points = {{0.01, 0, 0}, {0, 0.02, 0}};
  s.bbox0 = Eigen::Vector4d(0, 0, 10, 10);
  ScorePair(s, Benchmark::kObject, geometry::ErrorPath::kLightning, false, &r);
  EXPECT_NEAR(*r.add_m, 0.1, 1e-12);  // a pure translation offset
  EXPECT_FALSE(r.vcre_px.has_value());
}

TEST(Results, JsonlRoundTripKeepsEveryFieldIncludingInfinities) {
  PairResult r;
  r.method = "srpose", r.id = "a/b", r.scene = "s", r.query_name = "seq1/frame_00001.jpg";
  r.pose = {Rz(33.3), Eigen::Vector3d(0.1, 1.0 / 3, -2)};
  r.err_rot_deg = 1.0 / 7, r.err_t_deg = kInf, r.err_pose_deg = kInf;
  r.err_t_m = 0.25, r.add_s_m = kInf, r.vcre_px = 12.5;
  r.failed = true, r.failure = "why";
  r.detect_ms = 3.25, r.matches = 17, r.inliers = 9;
  const std::string path = testing::TempDir() + "/results.jsonl";
  WriteResultsJsonl(path, {r, r});
  const auto back = ReadResultsJsonl(path);
  ASSERT_EQ(back.size(), 2u);
  const PairResult& b = back[0];
  EXPECT_EQ(b.id, r.id);
  EXPECT_EQ(b.query_name, r.query_name);
  EXPECT_EQ(b.pose.R, r.pose.R);  // doubles written with round-trip precision
  EXPECT_EQ(b.pose.t, r.pose.t);
  EXPECT_EQ(b.err_rot_deg, r.err_rot_deg);
  EXPECT_EQ(b.err_t_deg, kInf);
  EXPECT_EQ(*b.add_s_m, kInf);
  EXPECT_FALSE(b.add_m.has_value());
  EXPECT_EQ(*b.vcre_px, 12.5);
  EXPECT_TRUE(b.failed);
  EXPECT_EQ(b.matches, 17);
  WriteFileAtomic(path, "{\"method\": 1}\n");
  EXPECT_THROW(ReadResultsJsonl(path), Error);
}

TEST(Summary, RecomputedFromResultsJsonlGivesTheSameNumbers) {
  const FakeDataset dataset(6);
  std::vector<std::unique_ptr<Method>> methods;
  methods.push_back(std::make_unique<FakeMethod>("srpose", false));
  methods.push_back(std::make_unique<FakeMethod>("sift-ransac", true));
  EvalSettings settings;
  settings.benchmark = Benchmark::kSyntheticMapFree;
  settings.options.warmup = 0;
  settings.progress = false;
  const std::string dir = testing::TempDir();
  settings.out_dir = dir;
  const auto results = Evaluate(dataset, methods, settings);
  ASSERT_EQ(results.size(), 12u);
  RunInfo info;
  info.dataset = "synthetic-mapfree";
  info.benchmark = settings.benchmark;
  WriteRunFiles(dir, info, results);

  // Recompute the summary from results.jsonl alone, re-scoring each pair from its poses.
  const auto loaded = ReadResultsJsonl(dir + "/results.jsonl");
  ASSERT_EQ(loaded.size(), results.size());
  std::vector<PairResult> rescored;
  for (PairResult r : loaded) {
    PairSample s;
    s.T_0to1 = r.gt;
    s.view1 = Sample(0).view1;
    const bool baseline = r.method != "srpose";
    ScorePair(s, info.benchmark, geometry::ParseErrorPath(r.error_path), baseline, &r);
    rescored.push_back(r);
  }
  const auto summary = nlohmann::json::parse(ReadFile(dir + "/summary.json"));
  EXPECT_EQ(SummaryJson(info, SummarizeAll(loaded, info.benchmark))["rows"], summary["rows"]);
  EXPECT_EQ(SummaryJson(info, SummarizeAll(rescored, info.benchmark))["rows"], summary["rows"]);

  // Spot checks by hand. SRPose, path (a): rotation errors 0 (floor 0.2564), 1, 2, inf
  // (pair 3 failed), 4, 5 degrees; translation exact up to the floor for i = 0 and the x
  // offset 0.01 i m. Lower median of the 6 rotation errors = 2nd smallest + 1 = 2.
  const auto& rows = summary["rows"];
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0]["method"], "srpose");
  EXPECT_EQ(rows[0]["error_path"], "a");
  EXPECT_EQ(rows[0]["failed"], 1);
  EXPECT_NEAR(rows[0]["metrics"]["rot_med_deg"].get<double>(), 2.0, 1e-3);
  EXPECT_EQ(rows[0]["metrics"]["rot_mean_deg"], "inf");
  EXPECT_NEAR(rows[0]["metrics"]["rot_acc@30"].get<double>(), 100.0 * 5 / 6, 1e-9);
  // Baselines: path (b), the failure scores 180; numpy median of 0, 1, 2, 4, 5, 180 = 3.
  EXPECT_EQ(rows[1]["error_path"], "b");
  EXPECT_NEAR(rows[1]["metrics"]["rot_med_deg"].get<double>(), 3.0, 1e-6);
  EXPECT_FALSE(rows[1]["metrics"].contains("t_med_m"));  // unit translations
  EXPECT_FALSE(rows[1]["metrics"].contains("vcre_med_px"));
  EXPECT_TRUE(rows[0]["metrics"].contains("vcre_med_px"));
  // Mean detect time of SRPose: pairs 0..5 minus the failed one: (1+2+3+5+6) / 6 pairs.
  EXPECT_NEAR(rows[0]["times_ms"]["detect"].get<double>(), 17.0 / 6, 1e-12);
}

TEST(Summary, MarkdownAndCompareTables) {
  MethodSummary s;
  s.method = "srpose", s.error_path = "a", s.pairs = 2;
  s.metrics = {{"auc@5", 12.3456}, {"auc@10", 50}, {"auc@20", 75}};
  RunInfo info;
  info.dataset = "scannet", info.split = "test", info.threads = 2;
  const std::string md = SummaryMarkdown(info, {s});
  EXPECT_NE(md.find("| srpose | a | 2 | 0 | 12.35 | 50.00 | 75.00 |"), std::string::npos) << md;
  EXPECT_NE(md.find("Threads: 2"), std::string::npos);
  const auto j = SummaryJson(info, {s});
  const std::string table = CompareTable({"runA", "runB"}, {j, j});
  EXPECT_NE(table.find("| runA | scannet | srpose | a | 2 | 12.35 | 50.00 | 75.00 |"),
            std::string::npos)
      << table;
  EXPECT_NE(table.find("| runB |"), std::string::npos);
}

// precision_pose.png plots the quantity the pose AUC integrates (the supplementary's
// precision curve: the fraction of pairs whose pose error is below the threshold, against
// the threshold in degrees): its area up to 5, 10 and 20 degrees over the threshold is
// AUC@5/10/20, to the plot's 0.15-degree grid.
TEST(Report, PrecisionCurveAreaIsThePoseAuc) {
  std::mt19937 rng(7);
  std::exponential_distribution<double> error(1.0 / 8.0);  // degrees, median ~5.5
  std::vector<double> errors(400);
  for (double& e : errors) e = error(rng);
  const auto xs = [] {
    std::vector<double> x;
    for (int i = 0; i <= 200; ++i) x.push_back(30.0 * i / 200);  // the plot's grid
    return x;
  }();
  const auto y = PrecisionCurve(errors, xs);
  for (double threshold : {5.0, 10.0, 20.0}) {
    double area = 0;
    for (size_t i = 1; i < xs.size() && xs[i] <= threshold + 1e-9; ++i) {
      area += 0.5 * (y[i] + y[i - 1]) * (xs[i] - xs[i - 1]);
    }
    EXPECT_NEAR(area / threshold, metrics::PoseAuc(errors, threshold), 0.15 / threshold)
        << threshold;
  }
}

TEST(Report, PrecisionCurveAndSubmissionFromRecords) {
  // Values 1, 2, 3: fraction strictly below 0, 1, 2.5, 4 is 0, 0, 2/3, 1.
  const auto y = PrecisionCurve({1, 2, 3}, {0, 1, 2.5, 4});
  EXPECT_EQ(y, (std::vector<double>{0, 0, 2.0 / 3, 1}));
  PairResult a, b;
  a.method = b.method = "srpose";
  a.scene = b.scene = "s00001";
  a.query_name = "seq1/frame_00000.jpg", b.query_name = "seq1/frame_00005.jpg";
  a.pose = {Rz(90), Eigen::Vector3d(1, 2, 3)};  // b failed: NaN pose -> identity
  const Submission sub = MakeSubmission({a, b}, "srpose");
  ASSERT_EQ(sub.at("s00001").size(), 2u);
  EXPECT_EQ(sub.at("s00001")[1].q_wxyz, Eigen::Vector4d(1, 0, 0, 0));
  EXPECT_EQ(sub.at("s00001")[0].t, Eigen::Vector3d(1, 2, 3));
  EXPECT_THROW(MakeSubmission({a}, "sift-ransac"), Error);
}

}  // namespace
}  // namespace srpose::eval
