#include "srpose/eval/results.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/metrics/add.h"
#include "srpose/metrics/statistics.h"
#include "srpose/metrics/vcre.h"

namespace srpose::eval {
namespace {

using nlohmann::json;

constexpr double kInf = std::numeric_limits<double>::infinity();

const std::vector<std::pair<Benchmark, const char*>>& BenchmarkNames() {
  static const std::vector<std::pair<Benchmark, const char*>> names = {
      {Benchmark::kPoseAuc, "pose-auc"},
      {Benchmark::kMatterport, "matterport"},
      {Benchmark::kObject, "object"},
      {Benchmark::kMapFree, "mapfree"},
      {Benchmark::kSynthetic, "synthetic"},
      {Benchmark::kSyntheticObject, "synthetic-object"},
      {Benchmark::kSyntheticMapFree, "synthetic-mapfree"}};
  return names;
}

json MatrixJson(const Eigen::Matrix3d& M) {
  json rows = json::array();
  for (int i = 0; i < 3; ++i)
    rows.push_back({JsonNumber(M(i, 0)), JsonNumber(M(i, 1)), JsonNumber(M(i, 2))});
  return rows;
}

json VectorJson(const Eigen::Vector3d& v) {
  return {JsonNumber(v.x()), JsonNumber(v.y()), JsonNumber(v.z())};
}

Eigen::Matrix3d MatrixFromJson(const json& j, const std::string& where) {
  SRPOSE_CHECK(j.is_array() && j.size() == 3, where, ": expected a 3x3 matrix, got ", j.dump());
  Eigen::Matrix3d M;
  for (int i = 0; i < 3; ++i) {
    SRPOSE_CHECK(j[i].is_array() && j[i].size() == 3, where, ": expected a 3x3 matrix, got ",
                 j.dump());
    for (int k = 0; k < 3; ++k) M(i, k) = NumberFromJson(j[i][k], where);
  }
  return M;
}

Eigen::Vector3d VectorFromJson(const json& j, const std::string& where) {
  SRPOSE_CHECK(j.is_array() && j.size() == 3, where, ": expected 3 numbers, got ", j.dump());
  return {NumberFromJson(j[0], where), NumberFromJson(j[1], where), NumberFromJson(j[2], where)};
}

void PutOptional(json* j, const char* key, const std::optional<double>& v) {
  if (v) (*j)[key] = JsonNumber(*v);
}

std::optional<double> GetOptional(const json& j, const char* key, const std::string& where) {
  if (!j.contains(key)) return std::nullopt;
  return NumberFromJson(j.at(key), where + ": " + key);
}

double Get(const json& j, const char* key, const std::string& where) {
  SRPOSE_CHECK(j.contains(key), where, ": missing field '", key, "'");
  return NumberFromJson(j.at(key), where + ": " + key);
}

// Values of one optional field over the records that have it (all or none must).
std::optional<std::vector<double>> Collect(const std::vector<PairResult>& results,
                                           std::optional<double> PairResult::*field) {
  std::vector<double> values;
  for (const auto& r : results) {
    if (r.*field) values.push_back(*(r.*field));
  }
  if (values.empty() || values.size() != results.size()) return std::nullopt;
  return values;
}

void AddPoseMetrics(const std::vector<PairResult>& results, bool lower_median, MethodSummary* s) {
  std::vector<double> pose, rot, t_deg;
  for (const auto& r : results) {
    pose.push_back(r.err_pose_deg), rot.push_back(r.err_rot_deg), t_deg.push_back(r.err_t_deg);
  }
  auto median = [&](const std::vector<double>& v) {
    return lower_median ? metrics::LowerMedian(v) : metrics::NumpyMedian(v);
  };
  for (double tau : {5.0, 10.0, 20.0}) {
    s->metrics.push_back(
        {"auc@" + std::to_string(static_cast<int>(tau)), 100 * metrics::PoseAuc(pose, tau)});
  }
  s->metrics.push_back({"rot_med_deg", median(rot)});
  s->metrics.push_back({"rot_mean_deg", metrics::Mean(rot)});
  s->metrics.push_back({"rot_acc@15", 100 * metrics::FractionBelow(rot, 15)});
  s->metrics.push_back({"rot_acc@30", 100 * metrics::FractionBelow(rot, 30)});
  s->metrics.push_back({"t_angle_med_deg", median(t_deg)});
  if (const auto t_m = Collect(results, &PairResult::err_t_m)) {
    s->metrics.push_back({"t_med_m", median(*t_m)});
    s->metrics.push_back({"t_mean_m", metrics::Mean(*t_m)});
    s->metrics.push_back({"t_acc@0.1m", 100 * metrics::FractionBelow(*t_m, 0.1)});
    s->metrics.push_back({"t_acc@1m", 100 * metrics::FractionBelow(*t_m, 1.0)});
  }
}

void AddObjectAndMapFreeMetrics(const std::vector<PairResult>& results, MethodSummary* s) {
  if (const auto add = Collect(results, &PairResult::add_m)) {
    s->metrics.push_back({"add_auc", 100 * metrics::ThresholdAuc(*add)});
  }
  if (const auto add_s = Collect(results, &PairResult::add_s_m)) {
    s->metrics.push_back({"add_s_auc", 100 * metrics::ThresholdAuc(*add_s)});
  }
  const size_t n = results.size();
  if (const auto vcre = Collect(results, &PairResult::vcre_px)) {
    s->metrics.push_back({"vcre_prec@90px", 100 * metrics::VcrePrecision(*vcre, n)});
    s->metrics.push_back({"vcre_med_px", metrics::NumpyMedian(*vcre)});
  }
  const auto t_m = Collect(results, &PairResult::mapfree_t_m);
  const auto rot = Collect(results, &PairResult::mapfree_rot_deg);
  if (t_m && rot) {
    std::vector<metrics::MapFreeError> errors;
    for (size_t i = 0; i < n; ++i) errors.push_back({(*t_m)[i], (*rot)[i]});
    s->metrics.push_back({"mapfree_t_med_m", metrics::NumpyMedian(*t_m)});
    s->metrics.push_back({"mapfree_rot_med_deg", metrics::NumpyMedian(*rot)});
    s->metrics.push_back(
        {"mapfree_prec@0.25m5deg", 100 * metrics::MapFreePosePrecision(errors, n)});
  }
  if (const auto bench = Collect(results, &PairResult::vcre_benchmark_px)) {
    s->metrics.push_back({"vcre_benchmark_prec@90px", 100 * metrics::VcrePrecision(*bench, n)});
  }
}

std::string FormatValue(const std::string& key, double v) {
  if (std::isnan(v)) return "-";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[32];
  const bool one_decimal = key == "add_auc" || key == "add_s_auc";
  const bool three = key.size() > 2 && key.compare(key.size() - 2, 2, "_m") == 0;
  std::snprintf(buf, sizeof(buf), "%.*f", one_decimal ? 1 : three ? 3 : 2, v);
  return buf;
}

std::string MarkdownRow(const std::vector<std::string>& cells) {
  std::string row = "|";
  for (const auto& c : cells) row += " " + c + " |";
  return row + "\n";
}

}  // namespace

const char* BenchmarkName(Benchmark benchmark) {
  for (const auto& [b, name] : BenchmarkNames()) {
    if (b == benchmark) return name;
  }
  return "?";
}

Benchmark ParseBenchmark(const std::string& name) {
  for (const auto& [b, n] : BenchmarkNames()) {
    if (name == n) return b;
  }
  SRPOSE_FAIL("unknown benchmark '", name, "'");
}

bool IsObjectBenchmark(Benchmark b) {
  return b == Benchmark::kObject || b == Benchmark::kSyntheticObject;
}
bool IsMapFreeBenchmark(Benchmark b) {
  return b == Benchmark::kMapFree || b == Benchmark::kSyntheticMapFree;
}

void ScorePair(const PairSample& sample, Benchmark benchmark, geometry::ErrorPath path,
               bool nan_is_180, PairResult* r) {
  r->gt = sample.T_0to1;
  r->error_path = geometry::ErrorPathName(path);
  geometry::PoseError e = geometry::ComputePoseError(path, r->pose, r->gt, nan_is_180);
  const bool finite = geometry::IsFinite(r->pose);
  if (!finite && !(nan_is_180 && path == geometry::ErrorPath::kNumpy)) e = {kInf, kInf};
  r->err_rot_deg = e.rot_deg, r->err_t_deg = e.t_deg, r->err_pose_deg = e.pose_deg();
  r->err_t_m.reset(), r->add_m.reset(), r->add_s_m.reset(), r->vcre_px.reset();
  r->mapfree_t_m.reset(), r->mapfree_rot_deg.reset(), r->vcre_benchmark_px.reset();
  if (!r->metric_translation) return;  // a unit direction has no metric errors
  r->err_t_m = finite ? geometry::TranslationDistance(r->pose, r->gt) : kInf;
  if (IsObjectBenchmark(benchmark) && !sample.object_points.empty()) {
    r->add_m = finite ? metrics::Add(sample.object_points, r->pose, r->gt) : kInf;
    r->add_s_m = finite ? metrics::AddS(sample.object_points, r->pose, r->gt) : kInf;
  }
  if (IsMapFreeBenchmark(benchmark)) {
    const geometry::Camera& query = sample.view1.camera;
    r->vcre_px = metrics::Vcre(r->pose, r->gt, query);
    r->vcre_benchmark_px = metrics::Vcre(r->pose, r->gt, query, metrics::VcreResidual::kBenchmark);
    const metrics::MapFreeError m =
        finite ? metrics::MapFreePoseError(r->pose, r->gt) : metrics::MapFreeError{kInf, kInf};
    r->mapfree_t_m = m.t_m, r->mapfree_rot_deg = m.rot_deg;
  }
}

json JsonNumber(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return v;
}

double NumberFromJson(const json& j, const std::string& where) {
  if (j.is_number()) return j.get<double>();
  if (j.is_string()) {
    const std::string s = j.get<std::string>();
    if (s == "nan") return kNaN;
    if (s == "inf") return kInf;
    if (s == "-inf") return -kInf;
  }
  SRPOSE_FAIL(where, ": expected a number (or \"inf\" / \"nan\"), got ", j.dump());
}

json ToJson(const PairResult& r) {
  json j = {{"method", r.method},
            {"id", r.id},
            {"scene", r.scene},
            {"rotation", MatrixJson(r.pose.R)},
            {"translation", VectorJson(r.pose.t)},
            {"rotation_gt", MatrixJson(r.gt.R)},
            {"translation_gt", VectorJson(r.gt.t)},
            {"failed", r.failed},
            {"metric_translation", r.metric_translation},
            {"error_path", r.error_path},
            {"err_rot_deg", JsonNumber(r.err_rot_deg)},
            {"err_t_deg", JsonNumber(r.err_t_deg)},
            {"err_pose_deg", JsonNumber(r.err_pose_deg)},
            {"detect_ms", r.detect_ms},
            {"match_ms", r.match_ms},
            {"recover_ms", r.recover_ms},
            {"regress_ms", r.regress_ms},
            {"keypoints0", r.keypoints0},
            {"keypoints1", r.keypoints1}};
  if (!r.query_name.empty()) j["query_name"] = r.query_name;
  if (r.failed) j["failure"] = r.failure;
  if (r.matches >= 0) j["matches"] = r.matches;
  if (r.inliers >= 0) j["inliers"] = r.inliers;
  PutOptional(&j, "err_t_m", r.err_t_m);
  PutOptional(&j, "add_m", r.add_m);
  PutOptional(&j, "add_s_m", r.add_s_m);
  PutOptional(&j, "vcre_px", r.vcre_px);
  PutOptional(&j, "vcre_benchmark_px", r.vcre_benchmark_px);
  PutOptional(&j, "mapfree_t_m", r.mapfree_t_m);
  PutOptional(&j, "mapfree_rot_deg", r.mapfree_rot_deg);
  return j;
}

PairResult PairResultFromJson(const json& j, const std::string& where) {
  SRPOSE_CHECK(j.is_object(), where, ": expected a JSON object");
  PairResult r;
  try {
    r.method = j.at("method").get<std::string>();
    r.id = j.at("id").get<std::string>();
    r.scene = j.value("scene", "");
    r.query_name = j.value("query_name", "");
    r.failed = j.value("failed", false);
    r.failure = j.value("failure", "");
    r.metric_translation = j.value("metric_translation", true);
    r.error_path = j.value("error_path", "a");
    r.keypoints0 = j.value("keypoints0", 0);
    r.keypoints1 = j.value("keypoints1", 0);
    r.matches = j.value("matches", -1);
    r.inliers = j.value("inliers", -1);
  } catch (const json::exception& e) {
    SRPOSE_FAIL(where, ": ", e.what());
  }
  SRPOSE_CHECK(j.contains("rotation") && j.contains("translation") && j.contains("rotation_gt") &&
                   j.contains("translation_gt"),
               where, ": needs rotation, translation, rotation_gt and translation_gt");
  r.pose.R = MatrixFromJson(j["rotation"], where + ": rotation");
  r.pose.t = VectorFromJson(j["translation"], where + ": translation");
  r.gt.R = MatrixFromJson(j["rotation_gt"], where + ": rotation_gt");
  r.gt.t = VectorFromJson(j["translation_gt"], where + ": translation_gt");
  r.err_rot_deg = Get(j, "err_rot_deg", where);
  r.err_t_deg = Get(j, "err_t_deg", where);
  r.err_pose_deg = Get(j, "err_pose_deg", where);
  r.detect_ms = Get(j, "detect_ms", where);
  r.match_ms = Get(j, "match_ms", where);
  r.recover_ms = Get(j, "recover_ms", where);
  r.regress_ms = Get(j, "regress_ms", where);
  r.err_t_m = GetOptional(j, "err_t_m", where);
  r.add_m = GetOptional(j, "add_m", where);
  r.add_s_m = GetOptional(j, "add_s_m", where);
  r.vcre_px = GetOptional(j, "vcre_px", where);
  r.vcre_benchmark_px = GetOptional(j, "vcre_benchmark_px", where);
  r.mapfree_t_m = GetOptional(j, "mapfree_t_m", where);
  r.mapfree_rot_deg = GetOptional(j, "mapfree_rot_deg", where);
  return r;
}

void WriteResultsJsonl(const std::string& path, const std::vector<PairResult>& results) {
  std::string text;
  for (const auto& r : results) text += ToJson(r).dump() + "\n";
  WriteFileAtomic(path, text);
}

std::vector<PairResult> ReadResultsJsonl(const std::string& path) {
  std::istringstream in(ReadFile(path));
  std::vector<PairResult> results;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (line.empty()) continue;
    const std::string where = path + ":" + std::to_string(n);
    json j;
    try {
      j = json::parse(line);
    } catch (const json::exception& e) {
      SRPOSE_FAIL(where, ": not JSON (", e.what(), ")");
    }
    results.push_back(PairResultFromJson(j, where));
  }
  return results;
}

double MethodSummary::Metric(const std::string& key) const {
  for (const auto& [k, v] : metrics) {
    if (k == key) return v;
  }
  return kNaN;
}

MethodSummary Summarize(const std::vector<PairResult>& results, Benchmark benchmark) {
  SRPOSE_CHECK(!results.empty(), "summary: no pairs to summarise");
  MethodSummary s;
  s.method = results.front().method;
  s.error_path = results.front().error_path;
  for (const auto& r : results) {
    SRPOSE_CHECK(r.method == s.method && r.error_path == s.error_path, "summary: pair ", r.id,
                 " is ", r.method, " on path ", r.error_path, ", expected ", s.method, " on path ",
                 s.error_path);
    s.failed += r.failed;
    s.detect_ms += r.detect_ms, s.match_ms += r.match_ms;
    s.recover_ms += r.recover_ms, s.regress_ms += r.regress_ms;
  }
  s.pairs = static_cast<int>(results.size());
  for (double* t : {&s.detect_ms, &s.match_ms, &s.recover_ms, &s.regress_ms}) *t /= s.pairs;
  s.total_ms = s.detect_ms + s.match_ms + s.recover_ms + s.regress_ms;
  // Path (a) reports torch.median (lower middle), path (b) numpy.median.
  AddPoseMetrics(results, s.error_path == "a", &s);
  AddObjectAndMapFreeMetrics(results, &s);
  return s;
}

std::vector<MethodSummary> SummarizeAll(const std::vector<PairResult>& results,
                                        Benchmark benchmark) {
  std::vector<std::string> order;
  std::map<std::string, std::vector<PairResult>> groups;
  for (const auto& r : results) {
    if (!groups.count(r.method)) order.push_back(r.method);
    groups[r.method].push_back(r);
  }
  std::vector<MethodSummary> rows;
  for (const auto& m : order) rows.push_back(Summarize(groups[m], benchmark));
  return rows;
}

std::vector<std::string> TableColumns(Benchmark benchmark) {
  switch (benchmark) {
    case Benchmark::kPoseAuc:
      return {"auc@5", "auc@10", "auc@20"};
    case Benchmark::kMatterport:
      return {"rot_med_deg", "rot_mean_deg", "rot_acc@30", "t_med_m", "t_mean_m", "t_acc@1m"};
    case Benchmark::kObject:
      return {"rot_med_deg", "rot_mean_deg", "rot_acc@30", "t_med_m",
              "t_mean_m",    "t_acc@0.1m",   "add_auc",    "add_s_auc"};
    case Benchmark::kMapFree:
      return {"vcre_prec@90px", "vcre_med_px", "mapfree_t_med_m", "mapfree_rot_med_deg",
              "mapfree_prec@0.25m5deg"};
    case Benchmark::kSynthetic:
      return {"auc@5", "auc@10", "auc@20", "rot_med_deg", "t_angle_med_deg", "t_med_m"};
    case Benchmark::kSyntheticObject:
      return {"auc@5", "auc@10", "auc@20", "rot_med_deg", "t_med_m", "add_auc", "add_s_auc"};
    case Benchmark::kSyntheticMapFree:
      return {"auc@5",   "auc@10",         "auc@20",     "rot_med_deg",
              "t_med_m", "vcre_prec@90px", "vcre_med_px"};
  }
  return {};
}

std::string ColumnLabel(const std::string& key) {
  static const std::map<std::string, std::string> labels = {
      {"auc@5", "AUC@5°"},
      {"auc@10", "AUC@10°"},
      {"auc@20", "AUC@20°"},
      {"rot_med_deg", "Rot. med (°)"},
      {"rot_mean_deg", "Rot. mean (°)"},
      {"rot_acc@15", "Rot. @15° (%)"},
      {"rot_acc@30", "Rot. @30° (%)"},
      {"t_angle_med_deg", "t dir. med (°)"},
      {"t_med_m", "Trans. med (m)"},
      {"t_mean_m", "Trans. mean (m)"},
      {"t_acc@0.1m", "Trans. @10cm (%)"},
      {"t_acc@1m", "Trans. @1m (%)"},
      {"add_auc", "ADD AUC"},
      {"add_s_auc", "ADD-S AUC"},
      {"vcre_prec@90px", "VCRE @90px Prec. (%)"},
      {"vcre_med_px", "VCRE Med. (px)"},
      {"mapfree_t_med_m", "Med. trans (m)"},
      {"mapfree_rot_med_deg", "Med. rot (°)"},
      {"mapfree_prec@0.25m5deg", "Prec. 25cm 5° (%)"},
      {"vcre_benchmark_prec@90px", "VCRE bench. @90px (%)"},
      {"detect_ms", "Extract (ms)"},
      {"match_ms", "Match (ms)"},
      {"recover_ms", "Recover (ms)"},
      {"regress_ms", "Regress (ms)"},
      {"total_ms", "Total (ms)"}};
  auto it = labels.find(key);
  return it == labels.end() ? key : it->second;
}

json SummaryJson(const RunInfo& info, const std::vector<MethodSummary>& rows) {
  json out = {{"dataset", info.dataset},
              {"split", info.split},
              {"benchmark", BenchmarkName(info.benchmark)},
              {"checkpoint", info.checkpoint},
              {"device", info.device},
              {"threads", info.threads},
              {"warmup", info.warmup},
              {"columns", TableColumns(info.benchmark)}};
  json list = json::array();
  for (const auto& s : rows) {
    json metrics = json::object();
    for (const auto& [k, v] : s.metrics) metrics[k] = JsonNumber(v);
    list.push_back({{"method", s.method},
                    {"error_path", s.error_path},
                    {"pairs", s.pairs},
                    {"failed", s.failed},
                    {"metrics", metrics},
                    {"times_ms",
                     {{"detect", s.detect_ms},
                      {"match", s.match_ms},
                      {"recover", s.recover_ms},
                      {"regress", s.regress_ms},
                      {"total", s.total_ms}}}});
  }
  out["rows"] = list;
  return out;
}

std::string SummaryMarkdown(const RunInfo& info, const std::vector<MethodSummary>& rows) {
  const auto columns = TableColumns(info.benchmark);
  const std::vector<std::string> times = {"detect_ms", "match_ms", "recover_ms", "regress_ms",
                                          "total_ms"};
  std::ostringstream md;
  md << "# " << info.dataset << " / " << info.split << " (" << BenchmarkName(info.benchmark)
     << ")\n\n"
     << "Threads: " << info.threads << ", device " << info.device << ", " << info.warmup
     << " warm-up pass(es) before timing. AUCs and accuracies in percent.\n\n";
  std::vector<std::string> header = {"Method", "Path", "Pairs", "Failed"};
  for (const auto& c : columns) header.push_back(ColumnLabel(c));
  for (const auto& t : times) header.push_back(ColumnLabel(t));
  md << MarkdownRow(header) << MarkdownRow(std::vector<std::string>(header.size(), "---"));
  for (const auto& s : rows) {
    std::vector<std::string> cells = {s.method, s.error_path, std::to_string(s.pairs),
                                      std::to_string(s.failed)};
    for (const auto& c : columns) cells.push_back(FormatValue(c, s.Metric(c)));
    for (double t : {s.detect_ms, s.match_ms, s.recover_ms, s.regress_ms, s.total_ms}) {
      cells.push_back(FormatValue("ms", t));
    }
    md << MarkdownRow(cells);
  }
  return md.str();
}

std::string CompareTable(const std::vector<std::string>& run_names,
                         const std::vector<json>& summaries) {
  SRPOSE_CHECK(run_names.size() == summaries.size(), "compare: ", run_names.size(), " names for ",
               summaries.size(), " summaries");
  std::vector<std::string> columns;
  for (const auto& s : summaries) {
    for (const auto& c : s.at("columns")) {
      const std::string key = c.get<std::string>();
      if (std::find(columns.begin(), columns.end(), key) == columns.end()) columns.push_back(key);
    }
  }
  std::vector<std::string> header = {"Run", "Dataset", "Method", "Path", "Pairs"};
  for (const auto& c : columns) header.push_back(ColumnLabel(c));
  header.push_back(ColumnLabel("total_ms"));
  std::string out =
      MarkdownRow(header) + MarkdownRow(std::vector<std::string>(header.size(), "---"));
  for (size_t i = 0; i < summaries.size(); ++i) {
    for (const auto& row : summaries[i].at("rows")) {
      std::vector<std::string> cells = {
          run_names[i], summaries[i].value("dataset", "?"), row.at("method").get<std::string>(),
          row.at("error_path").get<std::string>(), std::to_string(row.at("pairs").get<int>())};
      const json& m = row.at("metrics");
      for (const auto& c : columns) {
        cells.push_back(m.contains(c) ? FormatValue(c, NumberFromJson(m[c], c)) : "-");
      }
      cells.push_back(FormatValue("ms", row.at("times_ms").at("total").get<double>()));
      out += MarkdownRow(cells);
    }
  }
  return out;
}

}  // namespace srpose::eval
