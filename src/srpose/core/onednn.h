// oneDNN's C API functions, found in the oneDNN the process already loaded (LibTorch's).
#pragma once

#include <torch/torch.h>

namespace srpose {

// The address of oneDNN's exported function `name`, or null where the loaded oneDNN does not
// export it (or none is loaded).
void* OneDnnSymbol(const char* name);

// Whether the loaded oneDNN exports its bf16 GEMM with float32 output (dnnl_gemm_bf16bf16f32)
// and runs it on this CPU.
bool HasOneDnnBf16Gemm();

// out (float32, rows contiguous) = alpha a b, or += alpha a b (`accumulate`), for 2-D bf16
// a and b with rows or columns contiguous, through oneDNN's bf16 GEMM: float32 accumulation
// written straight into out, no bf16 rounding of the product. False, with out untouched,
// where it cannot (no such GEMM, a layout it does not take).
bool OneDnnBf16GemmInto(torch::Tensor& out, const torch::Tensor& a, const torch::Tensor& b,
                        double alpha, bool accumulate);

}  // namespace srpose
