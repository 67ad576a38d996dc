#include "srpose/model/loss.h"

#include <torch/torch.h>

#include "srpose/core/error.h"
#include "srpose/geometry/rotation.h"

namespace srpose {

void LossOptions::Check() const {
  CheckKey(rotation_angle >= 0, "rotation_angle", rotation_angle, "must be >= 0");
  CheckKey(translation_angle >= 0, "translation_angle", translation_angle, "must be >= 0");
  CheckKey(translation >= 0, "translation", translation, "must be >= 0");
  CheckKey(translation_direction >= 0, "translation_direction", translation_direction,
           "must be >= 0");
}

std::vector<double> LossOptions::Weights() const {
  return {rotation_angle, translation_angle, translation, translation_direction};
}

const std::vector<std::string>& LossTermNames() {
  static const std::vector<std::string> names = {"rotation_angle", "translation_angle",
                                                 "translation", "translation_direction"};
  return names;
}

const torch::Tensor& LossTerms::Term(const std::string& name) const {
  const auto& names = LossTermNames();
  for (size_t i = 0; i < names.size() && i < terms.size(); ++i) {
    if (names[i] == name) return terms[i];
  }
  SRPOSE_FAIL("no loss term '", name, "'");
}

LossTerms PoseLoss(const torch::Tensor& R, const torch::Tensor& t, const torch::Tensor& R_gt,
                   const torch::Tensor& t_gt, const LossOptions& o) {
  namespace F = torch::nn::functional;
  const auto huber = F::HuberLossFuncOptions().delta(1.0).reduction(torch::kMean);
  LossTerms terms;
  terms.err_rotation = geometry::RotationAngle(R, R_gt);
  terms.err_t_angle = geometry::VectorAngle(t, t_gt);
  terms.err_translation = (t - t_gt).norm(2, -1);
  // Made in this order (the autograd graph's, so gradients sum as they always have).
  terms.terms.push_back(
      F::huber_loss(terms.err_rotation, torch::zeros_like(terms.err_rotation), huber));
  terms.terms.push_back(
      F::huber_loss(terms.err_t_angle, torch::zeros_like(terms.err_t_angle), huber));
  terms.terms.push_back(F::huber_loss(t, t_gt, huber));
  const auto unit = F::normalize(t, F::NormalizeFuncOptions().dim(-1));
  const auto unit_gt = F::normalize(t_gt, F::NormalizeFuncOptions().dim(-1));
  terms.terms.push_back(F::huber_loss(unit, unit_gt, huber));
  const std::vector<double> weights = o.Weights();
  // Summed left to right, as L is written: the float32 total of the released training.
  terms.total = weights[0] * terms.terms[0];
  for (size_t i = 1; i < terms.terms.size(); ++i) {
    terms.total = terms.total + weights[i] * terms.terms[i];
  }
  return terms;
}

}  // namespace srpose
