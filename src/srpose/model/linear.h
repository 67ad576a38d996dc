// The model's dense layers, y = x W^T + b, forward and backward through oneDNN's GEMMs: its
// float32 one for float32 CPU operands outside autocast (its kernels follow the CPU's ISA,
// whatever OpenBLAS, which LibTorch's own linear takes, was built or told to use:
// docs/PERFORMANCE.md, "oneDNN's float32 GEMM"), and under CPU bf16 autocast its bf16 one
// (bf16 copies of x and W, float32 accumulation into float32 y, dW and db, no bf16 rounding
// of the outputs), where the loaded oneDNN runs it. Anything else takes
// torch::nn::functional::linear, as before.
#pragma once

#include <torch/nn/modules/linear.h>
#include <torch/types.h>

#include <optional>

namespace srpose {

// The operand dtype of the oneDNN GEMM Linear below takes for these operands under the
// current autocast state (float32, or bf16 under CPU bf16 autocast), or none where it takes
// LibTorch's linear.
std::optional<torch::ScalarType> OneDnnLinearOperands(const torch::Tensor& x,
                                                      const torch::Tensor& weight);

// out = a b, or out += a b (`accumulate`), through oneDNN's GEMM, which reads transposed
// views as they are: Linear's products, for non-empty operands in the dtype
// OneDnnLinearOperands gave; a layout it does not take is refused by name.
void DenseProduct(torch::Tensor out, const torch::Tensor& a, const torch::Tensor& b,
                  bool accumulate);

// x [..., in], weight [out, in], bias [out] or undefined -> [..., out], differentiable in all
// three (first-order).
torch::Tensor Linear(const torch::Tensor& x, const torch::Tensor& weight,
                     const torch::Tensor& bias);
torch::Tensor Linear(const torch::nn::LinearImpl& layer, const torch::Tensor& x);

}  // namespace srpose
