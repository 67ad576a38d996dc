// srpose compare RUN_DIR...: several runs' summary.json side by side in one table, or, with
// --curves OUT.png, their training curves overlaid (each run's metrics.csv: the train loss
// and the validation median rotation error against the step), e.g. srpose beside the
// released training (scripts/released_train.py writes the same metrics.csv columns).
#include <spdlog/spdlog.h>

#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "srpose/cli/args.h"
#include "srpose/cli/commands.h"
#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/eval/results.h"
#include "srpose/train/metrics_log.h"
#include "srpose/viz/plot.h"

namespace srpose::cli {
namespace {

void PrintSummaries(const std::vector<std::string>& dirs) {
  std::vector<nlohmann::json> summaries;
  for (const auto& dir : dirs) {
    const std::string path = dir + "/summary.json";
    try {
      summaries.push_back(nlohmann::json::parse(ReadFile(path)));
    } catch (const nlohmann::json::exception& e) {
      SRPOSE_FAIL(path, ": not JSON (", e.what(), ")");
    }
    SRPOSE_CHECK(summaries.back().contains("rows") && summaries.back().contains("columns"), path,
                 ": not an srpose summary (no rows / columns)");
  }
  std::cout << eval::CompareTable(dirs, summaries);
}

// One run's train loss and validation rotation error as plot series, named after its folder.
std::pair<viz::Series, viz::Series> RunCurves(const std::string& dir) {
  const std::string path = dir + "/metrics.csv";
  const MetricsLog log = MetricsLog::FromCsv(ReadFile(path), path);
  const std::string name = std::filesystem::path(dir).filename().string();
  viz::Series loss{name, {}, {}}, rot{name, {}, {}};
  for (const MetricsRow& r : log.rows()) {
    viz::Series& s = r.phase == "train" ? loss : rot;
    s.xs.push_back(static_cast<double>(r.step));
    s.ys.push_back(r.phase == "train" ? r.loss : r.val_median_rot_deg);
  }
  SRPOSE_CHECK(!loss.xs.empty(), path, ": no train rows");
  return {loss, rot};
}

void WriteCurves(const std::vector<std::string>& dirs, const std::string& png) {
  viz::LinePlot loss{"training loss", "step", "loss", {}};
  viz::LinePlot rot{"validation", "step", "median rotation error (deg)", {}};
  rot.markers = true;
  for (const auto& dir : dirs) {
    auto [l, r] = RunCurves(dir);
    loss.series.push_back(std::move(l));
    rot.series.push_back(std::move(r));
  }
  cv::Mat picture;
  cv::hconcat(viz::RenderLinePlot(loss), viz::RenderLinePlot(rot), picture);
  std::vector<uchar> bytes;
  SRPOSE_CHECK(cv::imencode(".png", picture, bytes), png, ": cannot encode the picture");
  WriteFileAtomic(png, std::string(bytes.begin(), bytes.end()));
  spdlog::info("wrote {} ({} runs)", png, dirs.size());
}

}  // namespace

int RunCompare(int argc, char** argv) {
  Args args;
  args.Flag("curves", "OUT.png: overlay the runs' training curves (their metrics.csv)");
  args.Parse(argc, argv, 2);
  if (args.positional().empty()) {
    throw UsageError(
        "usage: srpose compare RUN_DIR... (folders holding summary.json), or "
        "srpose compare --curves OUT.png RUN_DIR... (folders holding metrics.csv)");
  }
  if (args.Has("curves")) {
    WriteCurves(args.positional(), args.Get("curves"));
  } else {
    PrintSummaries(args.positional());
  }
  return 0;
}

}  // namespace srpose::cli
