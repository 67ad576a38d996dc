// The SRPose training loss (docs/MODEL.md "Loss and training recipe"), with configurable weights
// (section `loss`):
//   L = w_r H(e_R) + w_ta H(e_ta) + w_t H(t - t_gt) + w_td H(t/|t| - t_gt/|t_gt|),
// H = Huber (delta 1, mean), e_R / e_ta = rotation / translation-direction angles (radians).
#pragma once

#include <torch/types.h>

#include <string>
#include <vector>

#include "srpose/core/config.h"

namespace srpose {

struct LossOptions {
  double rotation_angle = 1.0;
  double translation_angle = 1.0;
  double translation = 1.0;
  double translation_direction = 1.0;

  template <class V>
  void Visit(V& v) {
    v.Field("rotation_angle", rotation_angle, "weight of H(e_R)");
    v.Field("translation_angle", translation_angle, "weight of H(e_ta)");
    v.Field("translation", translation, "weight of H(t - t_gt)");
    v.Field("translation_direction", translation_direction, "weight of the unit-vector term");
  }
  void Check() const;
  // The weights in LossTermNames() order.
  std::vector<double> Weights() const;
};

// The terms of L in the order it sums them: rotation_angle, translation_angle, translation,
// translation_direction. The trainer logs each as metrics.csv's column loss_<name>.
const std::vector<std::string>& LossTermNames();

struct LossTerms {
  torch::Tensor total;               // scalar: the weighted sum of `terms`, in their order
  std::vector<torch::Tensor> terms;  // unweighted scalars, in LossTermNames() order
  // The term named `name`; throws naming an unknown one.
  const torch::Tensor& Term(const std::string& name) const;
  torch::Tensor err_rotation;     // [B] radians (clipped as the loss sees it)
  torch::Tensor err_translation;  // [B] |t - t_gt|
  torch::Tensor err_t_angle;      // [B] radians
};

// R, R_gt [B, 3, 3]; t, t_gt [B, 3].
LossTerms PoseLoss(const torch::Tensor& R, const torch::Tensor& t, const torch::Tensor& R_gt,
                   const torch::Tensor& t_gt, const LossOptions& options);

}  // namespace srpose
