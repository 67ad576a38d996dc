// The blocks' feed-forward network on [x, message]: Linear(2d, 2d), LayerNorm, GELU,
// Linear(2d, d) (model/srpose_model.cc's MakeFfn). Where oneDNN's GEMM takes the operands
// (model/linear.h) and the row passes run (norm_gelu.h) it is one autograd function:
// [x, message] written once, in the products' operand dtype (no float32 concatenation),
// LayerNorm and GELU in one pass per row straight into the second product's operand, and
// in backward one pass per row from the GELU's output gradient to the first product's,
// every gradient float32 (docs/PERFORMANCE.md, "The feed-forward network in one function").
// Elsewhere (CUDA, float64, CPUs without AVX2) the modules run one by one.
#pragma once

#include <torch/nn/modules/container/sequential.h>
#include <torch/types.h>

#include <memory>

#include "srpose/core/worker_pool.h"

namespace srpose {

// ffn([x, message]) for x and message [..., d]; `workers`: the model's pool of Threads()
// serial workers for the row passes, or null (then one is made when needed).
torch::Tensor FeedForward(torch::nn::Sequential ffn, const torch::Tensor& x,
                          const torch::Tensor& message,
                          const std::shared_ptr<WorkerPool>& workers = nullptr);

// Whether FeedForward takes its one function for these tokens (under the current autocast
// state) rather than the modules one by one.
bool FusesFeedForward(torch::nn::Sequential ffn, const torch::Tensor& x,
                      const torch::Tensor& message);

}  // namespace srpose
