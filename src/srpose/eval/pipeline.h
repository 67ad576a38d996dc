// `srpose eval` as a library call: builds the split, the methods (SRPose from a checkpoint,
// the matcher baselines), runs them on the same pairs and writes every output file.
#pragma once

#include <string>
#include <vector>

#include "srpose/core/config.h"
#include "srpose/core/precision.h"
#include "srpose/datasets/options.h"
#include "srpose/eval/options.h"
#include "srpose/eval/results.h"
#include "srpose/features/options.h"

namespace srpose::eval {

struct EvalJob {
  DataOptions data;
  DetectorOptions detector;  // the baselines' detectors (their names set per method)
  // What the user set explicitly (config files, --set): its `detector` keys are laid over
  // the detector the checkpoint records to serve SRPose (api/serving.h). Empty: as recorded.
  ConfigSource user_config;
  EvalOptions options;
  std::string checkpoint;  // needed by srpose, and by superpoint-mnn-ransac for weights
  std::string device = "cpu";
  Precision precision = Precision::kFp32;  // SRPose's regressor (model.precision, --precision)
  std::string detector_precision;          // SRPose's SuperPoint: "" = as served
  std::string out_dir = "runs/eval";
  std::string submission;  // map-free zip to write ("" = none)
  int threads = 0;         // <= 0: all cores
  bool progress = true;
};

struct EvalReport {
  RunInfo info;
  std::vector<MethodSummary> rows;
  std::string markdown;               // summary.md
  std::vector<std::string> pictures;  // curves and the time chart
};

EvalReport RunEvalJob(const EvalJob& job);

}  // namespace srpose::eval
