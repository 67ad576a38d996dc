#include "srpose/model/loss.h"

#include <torch/torch.h>

#include "srpose/geometry/rotation.h"

namespace srpose {

void LossOptions::Check() const {
  CheckKey(rotation_angle >= 0, "rotation_angle", rotation_angle, "must be >= 0");
  CheckKey(translation_angle >= 0, "translation_angle", translation_angle, "must be >= 0");
  CheckKey(translation >= 0, "translation", translation, "must be >= 0");
  CheckKey(translation_direction >= 0, "translation_direction", translation_direction,
           "must be >= 0");
}

LossTerms PoseLoss(const torch::Tensor& R, const torch::Tensor& t, const torch::Tensor& R_gt,
                   const torch::Tensor& t_gt, const LossOptions& o) {
  namespace F = torch::nn::functional;
  const auto huber = F::HuberLossFuncOptions().delta(1.0).reduction(torch::kMean);
  LossTerms terms;
  terms.err_rotation = geometry::RotationAngle(R, R_gt);
  terms.err_t_angle = geometry::VectorAngle(t, t_gt);
  terms.err_translation = (t - t_gt).norm(2, -1);
  terms.rotation_angle =
      F::huber_loss(terms.err_rotation, torch::zeros_like(terms.err_rotation), huber);
  terms.translation_angle =
      F::huber_loss(terms.err_t_angle, torch::zeros_like(terms.err_t_angle), huber);
  terms.translation = F::huber_loss(t, t_gt, huber);
  const auto unit = F::normalize(t, F::NormalizeFuncOptions().dim(-1));
  const auto unit_gt = F::normalize(t_gt, F::NormalizeFuncOptions().dim(-1));
  terms.translation_direction = F::huber_loss(unit, unit_gt, huber);
  terms.total = o.rotation_angle * terms.rotation_angle +
                o.translation_angle * terms.translation_angle + o.translation * terms.translation +
                o.translation_direction * terms.translation_direction;
  return terms;
}

}  // namespace srpose
