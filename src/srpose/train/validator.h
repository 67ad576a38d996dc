// The validation pass of a training run: the model in eval mode over the first pairs of the
// validation source, in batches, through the Regressor every inference caller serves it
// with, scored as the released validation scores (error path (a) of docs/DATA.md 9.1: the
// ground truth rounded to float32, as the released batches hold it).
#pragma once

#include <torch/types.h>

#include "srpose/core/precision.h"
#include "srpose/core/worker_pool.h"
#include "srpose/model/loss.h"
#include "srpose/model/srpose_model.h"
#include "srpose/train/feature_source.h"

namespace srpose {

struct ValidationResult {
  double loss = 0, auc5 = 0, auc10 = 0, auc20 = 0;
  double median_rot_deg = 0, median_t_deg = 0, median_t_m = 0;
  size_t pairs = 0;
};

struct ValidationSetup {
  int64_t batch_size = 1;
  size_t max_pairs = 0;  // 0: the whole source
  LossOptions loss;
  Precision precision = Precision::kFp32;
};

// Runs on the model's device; leaves the model in train mode.
ValidationResult Validate(SRPose model, const FeatureSource& val, const ValidationSetup& s,
                          WorkerPool* loader);

}  // namespace srpose
