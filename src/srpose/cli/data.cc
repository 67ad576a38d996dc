// srpose data: lists the pairs of a dataset split as JSON lines, optionally checking them,
// drawing them, or exporting their features as feature pair files (data.name features).
#include <spdlog/spdlog.h>

#include <cstdio>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "srpose/cli/args.h"
#include "srpose/cli/commands.h"
#include "srpose/cli/common_flags.h"
#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/datasets/export.h"
#include "srpose/datasets/pair.h"
#include "srpose/eval/evaluator.h"
#include "srpose/features/detector.h"
#include "srpose/train/export_features.h"
#include "srpose/viz/grid.h"

namespace srpose::cli {

namespace {

void WriteListing(const PairDataset& dataset, size_t limit, const std::string& out) {
  const size_t n = limit == 0 ? dataset.Size() : std::min(limit, dataset.Size());
  std::string text;
  for (size_t i = 0; i < n; ++i) text += PairJsonLine(dataset.Get(i)) + "\n";
  WriteFileAtomic(out, text);
  spdlog::info("wrote {} pairs to {}", n, out);
}

void ReportCheck(const DatasetCheck& check) {
  for (const auto& [scene, count] : check.pairs_per_scene) {
    std::printf("%s %zu\n", scene.empty() ? "(no scene)" : scene.c_str(), count);
  }
  std::printf("checked %zu pairs, %zu good, %zu bad\n", check.pairs,
              check.pairs - check.problems.size(), check.problems.size());
  const size_t shown = std::min<size_t>(check.problems.size(), 20);
  for (size_t i = 0; i < shown; ++i) std::fprintf(stderr, "  %s\n", check.problems[i].c_str());
  SRPOSE_CHECK(check.problems.empty(), "data --check: ", check.problems.size(), " of ", check.pairs,
               " pairs are bad; first: ", check.problems.front());
}

// The first `count` pairs as a contact sheet (the view-0 box drawn on object pairs).
void WriteGrid(const PairDataset& dataset, size_t count, const std::string& out) {
  std::vector<std::pair<cv::Mat, cv::Mat>> pairs;
  for (size_t i = 0; i < std::min(count, dataset.Size()); ++i) {
    PairSample s = dataset.Get(i);
    cv::Mat image0 = eval::ViewImage(s.view0).clone(), image1 = eval::ViewImage(s.view1);
    if (s.bbox0) {
      const Eigen::Vector4d& b = *s.bbox0;
      cv::rectangle(image0, cv::Point(b[0], b[1]), cv::Point(b[2], b[3]), cv::Scalar(0, 255, 0), 2);
    }
    pairs.emplace_back(image0, image1);
  }
  std::vector<uchar> png;
  SRPOSE_CHECK(
      cv::imencode(".png", viz::PairGrid(pairs, 200), png, {cv::IMWRITE_PNG_COMPRESSION, 9}), out,
      ": cannot encode the picture");
  WriteFileAtomic(out, std::string(png.begin(), png.end()));
  spdlog::info("wrote {} pairs to {}", pairs.size(), out);
}

}  // namespace

int RunData(int argc, char** argv) {
  Args args;
  args.Flag("config", "YAML config")
      .Repeated("set", "key=value config overrides")
      .Flag("split", "train, val or test (default test)")
      .Flag("limit", "only the first N pairs")
      .Flag("out", "JSON lines file, one pair per line (written atomically)")
      .Flag("check", "verify files, poses and intrinsics; print pairs per scene", true)
      .Flag("grid", "PNG of the first pairs (--limit, default 4), one row each")
      .Flag("export-features",
            "DIR: each pair's features by the config's detector (feature cache honoured) as "
            "DIR/<split>/NNNNNN.npz for data.name features; a stopped export resumes")
      .Flag("no-progress", "no progress bar", true);
  args.Parse(argc, argv, 2);
  if (!args.Has("out") && !args.Has("check") && !args.Has("grid") && !args.Has("export-features")) {
    throw UsageError("data needs --out FILE, --check, --grid FILE.png or --export-features DIR");
  }
  const int limit = args.GetInt("limit", 0);
  if (limit < 0) throw UsageError("--limit must be >= 0");
  const AppConfig config = ResolveConfig(args.Get("config"), args.All("set"), nullptr);
  // Keypoint-level synthetic pairs are no pair dataset: they can only be exported.
  if (args.Has("check") || args.Has("out") || args.Has("grid")) {
    const auto dataset = MakeDataset(config.data, args.Get("split", "test"));
    spdlog::info("{} {}: {} pairs in {} subsets", config.data.name, args.Get("split", "test"),
                 dataset->Size(), dataset->Subsets().size());
    if (args.Has("check")) ReportCheck(CheckDataset(*dataset, static_cast<size_t>(limit)));
    if (args.Has("out")) WriteListing(*dataset, static_cast<size_t>(limit), args.Get("out"));
    if (args.Has("grid")) WriteGrid(*dataset, limit > 0 ? limit : 4, args.Get("grid"));
  }
  if (args.Has("export-features")) {
    FeatureExport job;
    job.data = config.data;
    job.detector = config.detector;
    job.cache_dir = config.cache_dir;
    job.split = args.Get("split", "test");
    job.out_dir = args.Get("export-features");
    job.limit = static_cast<size_t>(limit);
    job.progress = !args.Has("no-progress");
    ExportFeaturePairs(job);
  }
  return 0;
}

}  // namespace srpose::cli
