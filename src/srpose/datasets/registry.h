// The datasets srpose knows: one table, from which data.name's choices, MakeDataset, the
// trainer's choice of feature source, the evaluation's metrics and `srpose bench --what
// loader` follow. A built-in dataset is one entry in registry.cc; another (a plugin, a
// test) is added with RegisterDataset at static initialisation (core/registry.h).
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "srpose/datasets/options.h"
#include "srpose/datasets/pair.h"

namespace srpose {

// What a dataset's pairs carry.
enum class PairContent {
  kImages,     // images (and calibration) a detector runs on
  kKeypoints,  // keypoint-level pairs made on the fly (synthetic_keypoints), no images
  kFeatures,   // features detected elsewhere, read from pair files (data.name features)
};

struct DatasetSpec {
  std::string name;
  std::string summary;  // one line for help texts
  PairContent content = PairContent::kImages;
  // Made by srpose itself: no files to read (`srpose bench --what loader` generates a scene).
  bool generated = false;
  // The pairs of a split ("train", "val" or "test"); unset for keypoint-level pairs, which
  // the trainer's feature source makes (train/feature_source.h).
  std::function<std::unique_ptr<PairDataset>(const DataOptions&, const std::string& split)> make;
  // The metrics its pairs are scored with: an eval benchmark name (eval/results.h:
  // pose-auc, matterport, object, mapfree, synthetic, synthetic-object, synthetic-mapfree).
  std::function<std::string(const DataOptions&)> benchmark;
  // How reports name the data (synthetic: synthetic-<task>); unset: the name.
  std::function<std::string(const DataOptions&)> report_name;
};

// Every dataset, the built-in ones first.
const std::vector<DatasetSpec>& Datasets();
const DatasetSpec* FindDataset(const std::string& name);
// Throws ConfigError("name", ...) listing the known names.
const DatasetSpec& DatasetNamed(const std::string& name);
std::vector<std::string> DatasetNames();
// The benchmark and report name of `options` (its entry's, or the defaults above).
std::string BenchmarkOf(const DataOptions& options);
std::string ReportNameOf(const DataOptions& options);

// Adds `spec` to the table from a file-scope initialiser
// (`const bool registered = RegisterDataset({...});`). Throws on a name taken, an entry
// without make or benchmark (unless keypoint-level), or a table already read.
bool RegisterDataset(DatasetSpec spec);

}  // namespace srpose
