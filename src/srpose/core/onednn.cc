#include "srpose/core/onednn.h"

#include <dlfcn.h>

#include <cstdint>

#include "srpose/core/error.h"

namespace srpose {

void* OneDnnSymbol(const char* name) {
  if (void* fn = dlsym(RTLD_DEFAULT, name)) return fn;
  // A Python extension's libraries are not in the global scope: ask the loaded oneDNN.
  for (const char* library : {"libdnnl.so.3", "libdnnl.so.2"}) {
    if (void* lib = dlopen(library, RTLD_LAZY | RTLD_NOLOAD)) {
      if (void* fn = dlsym(lib, name)) return fn;
    }
  }
  return nullptr;
}

namespace {

// dnnl_gemm_bf16bf16f32 (its C API: row-major, dnnl_dim_t = int64_t, bf16 as uint16_t;
// 0 = success).
using Bf16GemmFn = int (*)(char, char, int64_t, int64_t, int64_t, float, const uint16_t*, int64_t,
                           const uint16_t*, int64_t, float, float*, int64_t);
// The GEMM, where exported and implemented for this CPU (oneDNN answers "unimplemented"
// below the ISA its bf16 kernels need, e.g. when capped by ONEDNN_MAX_CPU_ISA): a 1x1x1
// product tells.
Bf16GemmFn ProbedBf16Gemm() {
  const auto fn = reinterpret_cast<Bf16GemmFn>(OneDnnSymbol("dnnl_gemm_bf16bf16f32"));
  if (!fn) return nullptr;
  const uint16_t one = 0x3f80;  // 1.0 in bf16
  float out = 0;
  return fn('N', 'N', 1, 1, 1, 1.0f, &one, 1, &one, 1, 0.0f, &out, 1) == 0 && out == 1.0f ? fn
                                                                                          : nullptr;
}
Bf16GemmFn Bf16Gemm() {
  static const Bf16GemmFn fn = ProbedBf16Gemm();
  return fn;
}

// A 2-D operand's row-major description: 'N' and its row stride, or, for the transpose of
// a row-major matrix, 'T' and that matrix's row stride; 0 when neither stride is 1.
char Layout(const torch::Tensor& x, int64_t* ld) {
  if (x.stride(1) == 1 && x.stride(0) >= x.size(1)) {
    *ld = x.stride(0);
    return 'N';
  }
  if (x.stride(0) == 1 && x.stride(1) >= x.size(0)) {
    *ld = x.stride(1);
    return 'T';
  }
  return 0;
}

using SgemmFn = int (*)(char, char, int64_t, int64_t, int64_t, float, const float*, int64_t,
                        const float*, int64_t, float, float*, int64_t);
SgemmFn Sgemm() {
  static const auto fn = reinterpret_cast<SgemmFn>(OneDnnSymbol("dnnl_sgemm"));
  return fn;
}

}  // namespace

bool HasOneDnnSgemm() { return Sgemm() != nullptr; }
bool HasOneDnnBf16Gemm() { return Bf16Gemm() != nullptr; }

void OneDnnSgemm(char ta, char tb, int64_t m, int64_t n, int64_t k, float alpha, const float* a,
                 int64_t lda, const float* b, int64_t ldb, float beta, float* c, int64_t ldc) {
  SRPOSE_CHECK(HasOneDnnSgemm(), "this LibTorch's oneDNN exports no dnnl_sgemm");
  const int status = Sgemm()(ta, tb, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc);
  SRPOSE_CHECK(status == 0, "dnnl_sgemm failed (status ", status, ")");
}

bool OneDnnGemmInto(torch::Tensor& out, const torch::Tensor& a, const torch::Tensor& b,
                    double alpha, bool accumulate) {
  const auto dtype = a.scalar_type();
  const bool bf16 = dtype == torch::kBFloat16;
  if ((bf16 ? !HasOneDnnBf16Gemm() : dtype != torch::kFloat32 || !HasOneDnnSgemm()) ||
      a.dim() != 2 || b.dim() != 2 || out.dim() != 2 || b.scalar_type() != dtype ||
      out.scalar_type() != torch::kFloat32 || a.numel() == 0 || b.numel() == 0) {
    return false;
  }
  int64_t lda = 0, ldb = 0, ldc = 0;
  const char ta = Layout(a, &lda), tb = Layout(b, &ldb);
  if (!ta || !tb || Layout(out, &ldc) != 'N') return false;
  const int64_t m = a.size(0), n = b.size(1), k = a.size(1);
  const float beta = accumulate ? 1.0f : 0.0f;
  if (!bf16) {
    OneDnnSgemm(ta, tb, m, n, k, static_cast<float>(alpha), a.data_ptr<float>(), lda,
                b.data_ptr<float>(), ldb, beta, out.data_ptr<float>(), ldc);
    return true;
  }
  const int status = Bf16Gemm()(ta, tb, m, n, k, static_cast<float>(alpha),
                                reinterpret_cast<const uint16_t*>(a.data_ptr<at::BFloat16>()), lda,
                                reinterpret_cast<const uint16_t*>(b.data_ptr<at::BFloat16>()), ldb,
                                beta, out.data_ptr<float>(), ldc);
  SRPOSE_CHECK(status == 0, "oneDNN's bf16 GEMM failed (status ", status, ")");
  return true;
}

}  // namespace srpose
