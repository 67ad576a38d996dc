#include "srpose/geometry/rotation.h"

#include <torch/torch.h>

namespace srpose::geometry {

torch::Tensor Rotation6dToMatrix(const torch::Tensor& r6) {
  const auto a = r6.narrow(-1, 0, 3);
  const auto b = r6.narrow(-1, 3, 3);
  const auto x = a / a.norm(2, -1, true).clamp_min(1e-8);
  auto z = torch::cross(x, b, -1);
  z = z / z.norm(2, -1, true).clamp_min(1e-8);
  const auto y = torch::cross(z, x, -1);
  return torch::stack({x, y, z}, -1);
}

torch::Tensor RotationAngle(const torch::Tensor& R, const torch::Tensor& R_gt, double clip) {
  const auto prod = torch::matmul(R.transpose(-2, -1), R_gt);
  const auto trace = prod.diagonal(0, -2, -1).sum(-1);
  return torch::acos(((trace - 1.0) / 2.0).clamp(-clip, clip));
}

torch::Tensor VectorAngle(const torch::Tensor& a, const torch::Tensor& b, double clip) {
  const auto cos = torch::cosine_similarity(a, b, -1, 1e-8);
  return torch::acos(cos.clamp(-clip, clip));
}

}  // namespace srpose::geometry
