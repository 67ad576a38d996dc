// The frozen regressor as every caller serves it (PoseEstimator, eval on feature pairs,
// `srpose infer --features`): regressor pairs in, one pose per pair out, at the serving
// precision, with the view-0 keypoints the model used and, when asked, its cross-attention.
#pragma once

#include <torch/types.h>

#include <cstdint>
#include <vector>

#include "srpose/core/precision.h"
#include "srpose/geometry/pose.h"
#include "srpose/model/pose_input.h"
#include "srpose/model/srpose_model.h"

namespace srpose {

struct RegressedPose {
  geometry::Pose T_0to1;       // as the model gives it: not finite when the forward was not
  std::vector<int64_t> used0;  // rows of view 0's keypoints the model used (object task: in
                               // the box), ascending
  torch::Tensor attention01;   // [used0, M1] float32 on the CPU: the last layer's
                               // head-averaged cross-attention, when asked
};

struct Regression {
  std::vector<RegressedPose> poses;  // in pair order
  double regress_ms = 0;             // the batch's forward (synchronised on CUDA)
};

class Regressor {
 public:
  // `model` in eval mode on its device; `precision` checked by the caller (CheckPrecision).
  Regressor(SRPose model, Precision precision);

  // One forward over `pairs` as one batch (MakePoseInput: padding and masks when more than
  // one); `attention` adds an untimed second forward that keeps the cross-attention. Throws
  // as MakePoseInput and the model's input checks do.
  Regression Run(const std::vector<RegressorPair>& pairs, bool attention = false) const;

  const SRPose& model() const { return model_; }

 private:
  SRPose model_;
  Precision precision_;
};

}  // namespace srpose
