#include "srpose/train/export_features.h"

#include <spdlog/spdlog.h>

#include <cstdio>
#include <filesystem>

#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/core/progress.h"
#include "srpose/datasets/feature_pairs.h"
#include "srpose/features/detector.h"
#include "srpose/train/feature_source.h"

namespace srpose {
namespace {

namespace fs = std::filesystem;

std::string PairFile(const std::string& dir, size_t index) {
  char name[32];
  std::snprintf(name, sizeof(name), "%06zu.npz", index);
  return (fs::path(dir) / name).string();
}

std::unique_ptr<Detector> ExportDetector(const FeatureExport& job) {
  SRPOSE_CHECK(job.detector.trainable == "none", "detector.trainable: an export detects with ",
               "frozen weights; set it to none");
  TensorMap weights;
  if (job.detector.HasWeights()) {
    SRPOSE_CHECK(!job.detector.weights.empty(), "detector.weights: ", job.detector.name,
                 " needs a checkpoint with extractor weights");
    weights = LoadExtractorWeights(job.detector.weights);
  }
  return MakeDetector(job.detector, weights);
}

}  // namespace

FeatureExportResult ExportFeaturePairs(const FeatureExport& job) {
  // Keypoint-level pairs and feature pairs carry their features: no detector runs.
  const auto detector = job.data.HasImages() ? ExportDetector(job) : nullptr;
  const auto source = MakeFeatureSource(job.data, job.split, detector.get(), job.cache_dir);
  const std::string dir = (fs::path(job.out_dir) / job.split).string();
  EnsureWritableDir(dir);
  const size_t n = job.limit > 0 ? std::min(job.limit, source->Size()) : source->Size();
  FeatureExportResult result;
  ProgressBar bar("export " + job.split, static_cast<int64_t>(n), "pairs", job.progress);
  for (size_t i = 0; i < n; ++i) {
    const std::string path = PairFile(dir, i);
    if (fs::exists(path)) {
      ++result.kept;
    } else {
      WriteFeaturePair(path, source->Get(i));
      ++result.written;
    }
    bar.Update(1);
  }
  bar.Finish();
  spdlog::info("{}: {} pair files written, {} already there", dir, result.written, result.kept);
  return result;
}

}  // namespace srpose
