// Shared helpers for model tests: small random models and inputs, their gradients, the
// nodes of an autograd graph.
#pragma once

#include <torch/torch.h>

#include <functional>
#include <map>
#include <memory>
#include <set>
#include <string>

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
  in.descriptors0 = torch::nn::functional::normalize(
      torch::randn({B, M, D}), torch::nn::functional::NormalizeFuncOptions().dim(-1));
  in.descriptors1 = torch::nn::functional::normalize(
      torch::randn({B, N, D}), torch::nn::functional::NormalizeFuncOptions().dim(-1));
  in.intrinsics0 = RandomK(B);
  in.intrinsics1 = RandomK(B);
  return in;
}

// A loss that depends on every output entry with distinct weights.
inline torch::Tensor WeightedSum(const PoseOutput& out) {
  const auto wr = torch::arange(9, out.rotation.options()).view({1, 3, 3}) + 1;
  const auto wt = torch::arange(3, out.translation.options()).view({1, 3}) - 1.5;
  return (out.rotation * wr).sum() + (out.translation * wt).sum();
}

struct ModelGradients {
  std::map<std::string, torch::Tensor> parameters;  // those that received a gradient
  torch::Tensor descriptors0, descriptors1;
};

// The gradients of WeightedSum(model(input)); the descriptors require grad as with a
// trainable detector.
inline ModelGradients Backward(SRPose& model, PoseInput input) {
  model->zero_grad();
  input.descriptors0 = input.descriptors0.detach().requires_grad_(true);
  input.descriptors1 = input.descriptors1.detach().requires_grad_(true);
  WeightedSum(model->forward(input)).backward();
  ModelGradients g;
  for (const auto& p : model->named_parameters()) {
    if (p.value().grad().defined()) g.parameters[p.key()] = p.value().grad().clone();
  }
  g.descriptors0 = input.descriptors0.grad();
  g.descriptors1 = input.descriptors1.grad();
  return g;
}

// Nodes reachable from root's grad_fn, counted by name.
inline std::map<std::string, int> GraphNodes(const torch::Tensor& root) {
  std::map<std::string, int> count;
  std::set<const torch::autograd::Node*> seen;
  std::function<void(const std::shared_ptr<torch::autograd::Node>&)> visit =
      [&](const std::shared_ptr<torch::autograd::Node>& node) {
        if (!node || !seen.insert(node.get()).second) return;
        ++count[node->name()];
        for (const auto& edge : node->next_edges()) visit(edge.function);
      };
  visit(root.grad_fn());
  return count;
}

}  // namespace srpose::testing
