// The model's dense layers, y = x W^T + b, forward and backward through oneDNN's GEMMs: its
// float32 one for float32 CPU operands outside autocast (its kernels follow the CPU's ISA,
// whatever OpenBLAS, which LibTorch's own linear takes, was built or told to use:
// docs/PERFORMANCE.md, "oneDNN's float32 GEMM"), and under CPU bf16 autocast its bf16 one
// (bf16 copies of x and W, float32 accumulation into float32 y, dW and db, no bf16 rounding
// of the outputs), where the loaded oneDNN runs it. Anything else takes
// torch::nn::functional::linear, as before.
#pragma once

#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/linear.h>
#include <torch/types.h>

namespace srpose {

// Whether Linear below takes one of oneDNN's GEMMs for these operands (under the current
// autocast state).
bool UsesOneDnnLinear(const torch::Tensor& x, const torch::Tensor& weight);

// x [..., in], weight [out, in], bias [out] or undefined -> [..., out], differentiable in all
// three (first-order).
torch::Tensor Linear(const torch::Tensor& x, const torch::Tensor& weight,
                     const torch::Tensor& bias);
torch::Tensor Linear(const torch::nn::LinearImpl& layer, const torch::Tensor& x);

// The blocks' feed-forward network (Linear, LayerNorm, GELU, Linear: model/srpose_model.cc's
// MakeFfn) on x, its two products through Linear.
torch::Tensor FeedForward(torch::nn::Sequential ffn, const torch::Tensor& x);

}  // namespace srpose
