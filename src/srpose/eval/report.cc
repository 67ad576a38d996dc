#include "srpose/eval/report.h"

#include <cmath>
#include <map>

#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/geometry/rotation.h"
#include "srpose/viz/plot.h"

namespace srpose::eval {
namespace {

std::vector<double> Linspace(double lo, double hi, int n) {
  std::vector<double> v(n);
  for (int i = 0; i < n; ++i) v[i] = lo + (hi - lo) * i / (n - 1);
  return v;
}

// Per method (first-appearance order), the values of one field.
std::vector<std::pair<std::string, std::vector<double>>> ByMethod(
    const std::vector<PairResult>& results, double (*field)(const PairResult&)) {
  std::vector<std::pair<std::string, std::vector<double>>> out;
  std::map<std::string, size_t> at;
  for (const auto& r : results) {
    const double v = field(r);
    if (std::isnan(v)) continue;  // not applicable to this record
    if (!at.count(r.method)) at[r.method] = out.size(), out.push_back({r.method, {}});
    out[at[r.method]].second.push_back(v);
  }
  return out;
}

std::string Curve(const std::string& dir, const std::string& file, const std::string& title,
                  const std::string& x_label, const std::vector<PairResult>& results,
                  double (*field)(const PairResult&), double max) {
  viz::LinePlot plot;
  plot.title = title;
  plot.x_label = x_label;
  plot.y_label = "fraction of pairs below";
  plot.y_min = 0, plot.y_max = 1.0, plot.x_min = 0, plot.x_max = max;
  const auto xs = Linspace(0, max, 201);
  for (const auto& [method, values] : ByMethod(results, field)) {
    plot.series.push_back({method, xs, PrecisionCurve(values, xs)});
  }
  const std::string path = dir + "/" + file;
  viz::WriteLinePlot(path, plot);
  return path;
}

double Opt(const std::optional<double>& v) { return v ? *v : NAN; }

}  // namespace

std::vector<double> PrecisionCurve(const std::vector<double>& values,
                                   const std::vector<double>& thresholds) {
  std::vector<double> y;
  for (double t : thresholds) {
    size_t n = 0;
    for (double v : values) n += v < t;
    y.push_back(values.empty() ? 0.0 : static_cast<double>(n) / values.size());
  }
  return y;
}

std::vector<std::string> WritePrecisionCurves(const std::string& dir,
                                              const std::vector<PairResult>& results,
                                              Benchmark benchmark) {
  std::vector<std::string> paths;
  paths.push_back(Curve(
      dir, "precision_pose.png", "Pose error (max of rotation, translation angle)",
      "threshold (deg)", results, [](const PairResult& r) { return r.err_pose_deg; }, 30));
  if (IsObjectBenchmark(benchmark)) {
    viz::LinePlot plot;
    plot.title = "ADD / ADD-S";
    plot.x_label = "threshold (m)";
    plot.y_label = "fraction of pairs at most";
    plot.y_min = 0, plot.y_max = 1, plot.x_min = 0, plot.x_max = 0.1;
    const auto xs = Linspace(0, 0.1, 201);
    using Field = double (*)(const PairResult&);
    const std::vector<std::pair<const char*, Field>> fields = {
        {" ADD", [](const PairResult& r) { return Opt(r.add_m); }},
        {" ADD-S", [](const PairResult& r) { return Opt(r.add_s_m); }}};
    for (const auto& [suffix, field] : fields) {
      for (const auto& [method, values] : ByMethod(results, field)) {
        std::vector<double> y;
        for (double x : xs) {
          size_t n = 0;
          for (double v : values) n += v <= x;  // 9.4: acc(tau) counts error <= tau
          y.push_back(static_cast<double>(n) / values.size());
        }
        plot.series.push_back({method + suffix, xs, y});
      }
    }
    paths.push_back(dir + "/precision_add.png");
    viz::WriteLinePlot(paths.back(), plot);
  }
  if (IsMapFreeBenchmark(benchmark)) {
    paths.push_back(Curve(
        dir, "precision_vcre.png", "VCRE", "threshold (px)", results,
        [](const PairResult& r) { return Opt(r.vcre_px); }, 200));
  }
  return paths;
}

std::string WriteTimeBreakdown(const std::string& dir, const std::vector<MethodSummary>& rows) {
  viz::BarChart chart;
  chart.title = "Mean time per pair";
  chart.y_label = "ms";
  chart.stacked = true;
  viz::BarSeries detect{"extract", {}}, match{"match", {}}, recover{"recover", {}},
      regress{"regress", {}};
  for (const auto& s : rows) {
    chart.categories.push_back(s.method);
    detect.values.push_back(s.detect_ms), match.values.push_back(s.match_ms);
    recover.values.push_back(s.recover_ms), regress.values.push_back(s.regress_ms);
  }
  chart.series = {detect, match, recover, regress};
  const std::string path = dir + "/time_breakdown.png";
  viz::WriteBarChart(path, chart);
  return path;
}

std::vector<MethodSummary> WriteRunFiles(const std::string& dir, const RunInfo& info,
                                         const std::vector<PairResult>& results) {
  EnsureWritableDir(dir);
  WriteResultsJsonl(dir + "/results.jsonl", results);
  const auto rows = SummarizeAll(results, info.benchmark);
  WriteFileAtomic(dir + "/summary.json", SummaryJson(info, rows).dump(2) + "\n");
  WriteFileAtomic(dir + "/summary.md", SummaryMarkdown(info, rows));
  return rows;
}

Submission MakeSubmission(const std::vector<PairResult>& results, const std::string& method) {
  Submission submission;
  for (const auto& r : results) {
    if (r.method != method) continue;
    SRPOSE_CHECK(!r.scene.empty() && !r.query_name.empty(), "submission: pair ", r.id,
                 " has no scene or query name");
    SubmissionPose p;
    p.frame = r.query_name;
    // A failed pair is submitted as the identity (the benchmark needs every query).
    const bool ok = geometry::IsFinite(r.pose);
    p.q_wxyz = ok ? geometry::MatrixToQuaternion(r.pose.R) : Eigen::Vector4d(1, 0, 0, 0);
    p.t = ok ? r.pose.t : Eigen::Vector3d::Zero();
    submission[r.scene].push_back(p);
  }
  SRPOSE_CHECK(!submission.empty(), "submission: no records of method ", method);
  return submission;
}

}  // namespace srpose::eval
