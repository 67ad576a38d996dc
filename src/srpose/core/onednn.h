// oneDNN's C API functions, found in the oneDNN the process already loaded (LibTorch's).
#pragma once

#include <torch/torch.h>

namespace srpose {

// The address of oneDNN's exported function `name`, or null where the loaded oneDNN does not
// export it (or none is loaded).
void* OneDnnSymbol(const char* name);

// Whether the loaded oneDNN exports its float32 GEMM (dnnl_sgemm). Its kernels follow the
// CPU's ISA (capped by ONEDNN_MAX_CPU_ISA), whatever kernel OpenBLAS was told to use.
bool HasOneDnnSgemm();

// Whether the loaded oneDNN exports its bf16 GEMM with float32 output (dnnl_gemm_bf16bf16f32)
// and runs it on this CPU.
bool HasOneDnnBf16Gemm();

// c = alpha op(a) op(b) + beta c through dnnl_sgemm, row-major with leading dimensions
// (ta, tb: 'N' or 'T'); threads with the calling thread's OpenMP count. Only where
// HasOneDnnSgemm().
void OneDnnSgemm(char ta, char tb, int64_t m, int64_t n, int64_t k, float alpha, const float* a,
                 int64_t lda, const float* b, int64_t ldb, float beta, float* c, int64_t ldc);

// out (float32, rows contiguous) = alpha a b, or += alpha a b (`accumulate`), for 2-D a and
// b with rows or columns contiguous, both float32 (dnnl_sgemm) or both bf16 (the bf16 GEMM:
// float32 accumulation written straight into out, no bf16 rounding of the product). False,
// with out untouched, where it cannot (no such GEMM, other dtypes, a layout it does not take).
bool OneDnnGemmInto(torch::Tensor& out, const torch::Tensor& a, const torch::Tensor& b,
                    double alpha, bool accumulate);

}  // namespace srpose
