// The fused inference's row softmax over a score tile in two passes per row (the prior, the
// mask bias and the maximum; then the exponentials and their sum), the normalisation left to
// the product with V: AVX-512, where the CPU and SRPOSE_CPU_PROFILE allow it.
#pragma once

#include <cstdint>

namespace srpose {

// Whether this CPU runs the functions below (core/cpu_profile.h CpuProfileAllowsAvx512).
bool HasSoftmaxRows();

// For each of `rows` rows of `cols` float32 scores s (row stride ld_s): s = s * prior + bias
// (prior [rows, cols] with row stride ld_p, bias [cols]; either may be null), then
// e = exp(s - max) and inv_sum[r] = 1 / sum e: the softmax is e * inv_sum. e is written over
// s (SoftmaxRows) or, rounded to nearest even, to the bf16 `weights` (row stride ld_w, bf16
// as uint16_t; s keeps the masked scores). Only where HasSoftmaxRows().
void SoftmaxRows(float* s, int64_t ld_s, const float* prior, int64_t ld_p, const float* bias,
                 int64_t rows, int64_t cols, float* inv_sum);
void Bf16SoftmaxRows(float* s, int64_t ld_s, const float* prior, int64_t ld_p, const float* bias,
                     int64_t rows, int64_t cols, uint16_t* weights, int64_t ld_w, float* inv_sum);

}  // namespace srpose
