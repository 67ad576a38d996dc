// The model's dense layers, y = x W^T + b, forward and backward through oneDNN's float32
// GEMM for float32 CPU operands outside autocast: its kernels follow the CPU's ISA (AVX-512
// where there is one), whatever OpenBLAS, which LibTorch's own linear takes, was built or
// told to use (docs/PERFORMANCE.md, "oneDNN's float32 GEMM"). Anything else takes
// torch::nn::functional::linear, as before.
#pragma once

#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/linear.h>
#include <torch/types.h>

namespace srpose {

// Whether Linear below takes oneDNN's GEMM for these operands.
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
