#include "srpose/model/softmax_rows.h"

#include <immintrin.h>

#include <limits>

#include "srpose/core/cpu_profile.h"
#include "srpose/core/error.h"

// GCC 12 warns that the reductions' and roundings' own _mm512_undefined_*() placeholders may
// be used uninitialised once inlined (a false positive of its intrinsics headers).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

namespace srpose {
namespace {

constexpr int kLanes = 16;

#define SRPOSE_AVX512 __attribute__((target("avx512f,avx512cd,avx512bw,avx512dq,avx512vl")))

// exp(x) for x <= 0: 2^n exp(r) with n = round(x log2 e) and |r| <= ln 2 / 2, exp(r) by its
// Taylor polynomial of degree 6 (relative error below 2e-7, under bf16's 2^-9 by far).
// Below -104 the result is 0, as expf's.
SRPOSE_AVX512 inline __m512 ExpNonPositive(__m512 x) {
  x = _mm512_max_ps(x, _mm512_set1_ps(-104.0f));
  const __m512 n = _mm512_roundscale_ps(_mm512_mul_ps(x, _mm512_set1_ps(1.44269504f)),
                                        _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m512 r = _mm512_fnmadd_ps(n, _mm512_set1_ps(0.693359375f), x);  // ln 2, high bits
  r = _mm512_fnmadd_ps(n, _mm512_set1_ps(-2.12194440e-4f), r);      // ln 2, the rest
  __m512 p = _mm512_set1_ps(1.0f / 720);
  for (const float c : {1.0f / 120, 1.0f / 24, 1.0f / 6, 0.5f, 1.0f, 1.0f}) {
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(c));
  }
  return _mm512_scalef_ps(p, n);
}

// float32 -> bf16, round to nearest even (finite inputs).
SRPOSE_AVX512 inline __m256i ToBf16(__m512 x) {
  const __m512i bits = _mm512_castps_si512(x);
  const __m512i odd = _mm512_and_si512(_mm512_srli_epi32(bits, 16), _mm512_set1_epi32(1));
  const __m512i rounded = _mm512_add_epi32(bits, _mm512_add_epi32(odd, _mm512_set1_epi32(0x7fff)));
  return _mm512_cvtepi32_epi16(_mm512_srli_epi32(rounded, 16));
}

// e over s (weights null) or into the bf16 weights.
SRPOSE_AVX512 void Rows(float* s, int64_t ld_s, const float* prior, int64_t ld_p, const float* bias,
                        int64_t rows, int64_t cols, uint16_t* weights, int64_t ld_w,
                        float* inv_sum) {
  const __m512 lowest = _mm512_set1_ps(-std::numeric_limits<float>::infinity());
  for (int64_t r = 0; r < rows; ++r) {
    float* row = s + r * ld_s;
    const float* p = prior ? prior + r * ld_p : nullptr;
    __m512 m = lowest;
    for (int64_t c = 0; c < cols; c += kLanes) {
      const __mmask16 k = cols - c >= kLanes ? 0xffff : (1u << (cols - c)) - 1;
      __m512 x = _mm512_maskz_loadu_ps(k, row + c);
      if (p) x = _mm512_mul_ps(x, _mm512_maskz_loadu_ps(k, p + c));
      if (bias) x = _mm512_add_ps(x, _mm512_maskz_loadu_ps(k, bias + c));
      _mm512_mask_storeu_ps(row + c, k, x);
      m = _mm512_mask_max_ps(m, k, m, x);
    }
    const __m512 max = _mm512_set1_ps(_mm512_reduce_max_ps(m));
    __m512 sum = _mm512_setzero_ps();
    uint16_t* w = weights ? weights + r * ld_w : nullptr;
    for (int64_t c = 0; c < cols; c += kLanes) {
      const __mmask16 k = cols - c >= kLanes ? 0xffff : (1u << (cols - c)) - 1;
      const __m512 e = ExpNonPositive(_mm512_sub_ps(_mm512_maskz_loadu_ps(k, row + c), max));
      if (w) {
        _mm256_mask_storeu_epi16(w + c, k, ToBf16(e));
      } else {
        _mm512_mask_storeu_ps(row + c, k, e);
      }
      sum = _mm512_mask_add_ps(sum, k, sum, e);
    }
    inv_sum[r] = 1.0f / _mm512_reduce_add_ps(sum);
  }
}

}  // namespace

bool HasSoftmaxRows() {
  static const bool avx512 = CpuProfileAllowsAvx512();
  return avx512;
}

void SoftmaxRows(float* s, int64_t ld_s, const float* prior, int64_t ld_p, const float* bias,
                 int64_t rows, int64_t cols, float* inv_sum) {
  SRPOSE_CHECK(HasSoftmaxRows(), "SoftmaxRows needs AVX-512 (F, CD, BW, DQ, VL)");
  Rows(s, ld_s, prior, ld_p, bias, rows, cols, nullptr, 0, inv_sum);
}

void Bf16SoftmaxRows(float* s, int64_t ld_s, const float* prior, int64_t ld_p, const float* bias,
                     int64_t rows, int64_t cols, uint16_t* weights, int64_t ld_w, float* inv_sum) {
  SRPOSE_CHECK(HasSoftmaxRows(), "Bf16SoftmaxRows needs AVX-512 (F, CD, BW, DQ, VL)");
  Rows(s, ld_s, prior, ld_p, bias, rows, cols, weights, ld_w, inv_sum);
}

}  // namespace srpose

#pragma GCC diagnostic pop
