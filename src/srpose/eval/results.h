// Per-pair evaluation records, their scoring, results.jsonl and the summary tables.
//
// A record holds the predicted and true T_0to1 (cam1_from_cam0), the errors under the
// row's error path (docs/DATA.md 9.1), the metrics that apply to the benchmark (ADD / ADD-S
// for objects, VCRE and the map-free errors for map-free) and the per-stage times. A
// failed pair is kept: SRPose failures score +inf, baseline failures 180 deg on path (b)
// (the released baselines' rule) and +inf elsewhere.
//
// JSON has no infinity: non-finite numbers are written as the strings "inf", "-inf" and
// "nan" and read back as such; a metric that does not apply is absent.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "srpose/datasets/pair.h"
#include "srpose/geometry/pose_error.h"

namespace srpose::eval {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Which paper table a run reports (from data.name and, for synthetic data, its task).
enum class Benchmark {
  kPoseAuc,
  kMatterport,
  kObject,
  kMapFree,
  kSynthetic,
  kSyntheticObject,
  kSyntheticMapFree
};
const char* BenchmarkName(Benchmark benchmark);
Benchmark ParseBenchmark(const std::string& name);
bool IsObjectBenchmark(Benchmark b);
bool IsMapFreeBenchmark(Benchmark b);

struct PairResult {
  std::string method, id, scene;
  std::string query_name;  // view-1 name relative to the dataset root (submission)
  // The predicted T_0to1 (NaN until a method gives one) and the ground truth.
  geometry::Pose pose{Eigen::Matrix3d::Constant(kNaN), Eigen::Vector3d::Constant(kNaN)};
  geometry::Pose gt;
  bool failed = false;
  std::string failure;  // why, when failed
  // Translation is metric (SRPose, depth + Procrustes) or a unit direction (RANSAC).
  bool metric_translation = true;
  std::string error_path = "a";
  double err_rot_deg = kNaN, err_t_deg = kNaN, err_pose_deg = kNaN;
  std::optional<double> err_t_m, add_m, add_s_m, vcre_px;
  std::optional<double> mapfree_t_m, mapfree_rot_deg, vcre_benchmark_px;
  double detect_ms = 0, match_ms = 0, recover_ms = 0, regress_ms = 0;
  int keypoints0 = 0, keypoints1 = 0, matches = -1, inliers = -1;  // -1: not a matcher
};

// Fills the errors of `r` (prediction and GT already set) from the sample: pose errors on
// `path` (nan_is_180 for baselines), metric translation error, ADD / ADD-S when the sample
// has object points, VCRE and map-free errors for map-free benchmarks.
void ScorePair(const PairSample& sample, Benchmark benchmark, geometry::ErrorPath path,
               bool nan_is_180, PairResult* r);

nlohmann::json ToJson(const PairResult& r);
PairResult PairResultFromJson(const nlohmann::json& j, const std::string& where);
void WriteResultsJsonl(const std::string& path, const std::vector<PairResult>& results);
std::vector<PairResult> ReadResultsJsonl(const std::string& path);

// Non-finite aware number <-> JSON.
nlohmann::json JsonNumber(double v);
double NumberFromJson(const nlohmann::json& j, const std::string& where);

// One table row: every metric that applies to the benchmark, keyed as in summary.json.
struct MethodSummary {
  std::string method, error_path;
  int pairs = 0, failed = 0;
  std::vector<std::pair<std::string, double>> metrics;                               // ordered
  double detect_ms = 0, match_ms = 0, recover_ms = 0, regress_ms = 0, total_ms = 0;  // means
  double Metric(const std::string& key) const;  // NaN when absent
};

// Summarises the records of one method.
MethodSummary Summarize(const std::vector<PairResult>& results, Benchmark benchmark);
// Groups by method, in order of first appearance.
std::vector<MethodSummary> SummarizeAll(const std::vector<PairResult>& results,
                                        Benchmark benchmark);

struct RunInfo {
  std::string dataset, split, checkpoint, device = "cpu";
  Benchmark benchmark = Benchmark::kPoseAuc;
  int threads = 1, warmup = 0;
};

nlohmann::json SummaryJson(const RunInfo& info, const std::vector<MethodSummary>& rows);
// The paper's table for the benchmark, as Markdown (one row per method).
std::string SummaryMarkdown(const RunInfo& info, const std::vector<MethodSummary>& rows);
// Several runs' summary.json side by side: one row per (run, method), the union of columns.
std::string CompareTable(const std::vector<std::string>& run_names,
                         const std::vector<nlohmann::json>& summaries);

// The columns of the paper's table for a benchmark (metric keys of MethodSummary).
std::vector<std::string> TableColumns(Benchmark benchmark);
std::string ColumnLabel(const std::string& key);

}  // namespace srpose::eval
