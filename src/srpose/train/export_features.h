// `srpose data --export-features`: a configured dataset's pairs as feature pair files
// (datasets/feature_pairs.h), detected by the config's detector through the feature cache
// (keypoint-level synthetic pairs as they are), so that they can be trained on many times
// (data.name features), or by other code.
#pragma once

#include <cstddef>
#include <string>

#include "srpose/datasets/options.h"
#include "srpose/features/options.h"

namespace srpose {

struct FeatureExport {
  DataOptions data;
  DetectorOptions detector;
  std::string cache_dir;
  std::string split = "test";
  std::string out_dir;  // the files go to <out_dir>/<split>/NNNNNN.npz (pair index, from 0)
  size_t limit = 0;     // the first N pairs only (0: all)
  bool progress = true;
};

struct FeatureExportResult {
  size_t written = 0;  // files written by this call
  size_t kept = 0;     // files already there (a stopped export resumes), left as they are
};

// Each file is written atomically, so a present one is complete; an export that was stopped
// resumes where it stopped. Throws srpose::Error naming the pair or file on failure.
FeatureExportResult ExportFeaturePairs(const FeatureExport& job);

}  // namespace srpose
