// Shared helpers for model tests: small random models and inputs.
#pragma once

#include <torch/torch.h>

#include "srpose/model/srpose_model.h"

namespace srpose::testing {

inline ModelOptions SmallOptions(const std::string& task = "scene") {
  ModelOptions o;
  o.n_layers = 2;
  o.num_heads = 4;
  o.d_model = 32;
  o.task = task;
  return o;
}

inline torch::Tensor RandomK(int64_t B, double w = 640, double h = 480) {
  auto K = torch::zeros({B, 3, 3});
  for (int64_t b = 0; b < B; ++b) {
    K[b][0][0] = 400 + 200 * torch::rand({}).item<double>();
    K[b][1][1] = 400 + 200 * torch::rand({}).item<double>();
    K[b][0][2] = w / 2 + 10 * torch::randn({}).item<double>();
    K[b][1][2] = h / 2 + 10 * torch::randn({}).item<double>();
    K[b][2][2] = 1;
  }
  return K;
}

inline PoseInput RandomInput(int64_t B, int64_t M, int64_t N, int64_t D) {
  PoseInput in;
  in.keypoints0 = torch::rand({B, M, 2}) * torch::tensor({640.0f, 480.0f});
  in.keypoints1 = torch::rand({B, N, 2}) * torch::tensor({640.0f, 480.0f});
  in.descriptors0 = torch::nn::functional::normalize(torch::randn({B, M, D}),
                                                     torch::nn::functional::NormalizeFuncOptions().dim(-1));
  in.descriptors1 = torch::nn::functional::normalize(torch::randn({B, N, D}),
                                                     torch::nn::functional::NormalizeFuncOptions().dim(-1));
  in.intrinsics0 = RandomK(B);
  in.intrinsics1 = RandomK(B);
  return in;
}

}  // namespace srpose::testing
