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

SRPOSE_AVX512 inline __mmask16 Tail(int64_t cols, int64_t c) {
  return cols - c >= kLanes ? 0xffff : static_cast<__mmask16>((1u << (cols - c)) - 1);
}

// The masked scores of row r at columns [c, c + 16) (lanes beyond k are 0).
SRPOSE_AVX512 inline __m512 MaskedScores(const ScoreTile& t, int64_t r, int64_t c, __mmask16 k) {
  __m512 x = _mm512_maskz_loadu_ps(k, t.raw + r * t.ld_raw + c);
  if (t.prior) x = _mm512_mul_ps(x, _mm512_maskz_loadu_ps(k, t.prior + r * t.ld_prior + c));
  if (t.keep) x = _mm512_mul_ps(x, _mm512_maskz_loadu_ps(k, t.keep + c));
  if (t.bias) x = _mm512_add_ps(x, _mm512_maskz_loadu_ps(k, t.bias + c));
  return x;
}

// Pass 1 writes the masked scores to e and takes the maximum; pass 2 writes exp(e - max) over
// e (weights null) or into the bf16 weights, and sums it.
SRPOSE_AVX512 void Rows(const ScoreTile& t, float* e, int64_t ld_e, uint16_t* weights, int64_t ld_w,
                        float* row_max, float* inv_sum) {
  const __m512 lowest = _mm512_set1_ps(-std::numeric_limits<float>::infinity());
  for (int64_t r = 0; r < t.rows; ++r) {
    float* row = e + r * ld_e;
    __m512 m = lowest;
    for (int64_t c = 0; c < t.cols; c += kLanes) {
      const __mmask16 k = Tail(t.cols, c);
      const __m512 x = MaskedScores(t, r, c, k);
      _mm512_mask_storeu_ps(row + c, k, x);
      m = _mm512_mask_max_ps(m, k, m, x);
    }
    const float row_maximum = _mm512_reduce_max_ps(m);
    const __m512 max = _mm512_set1_ps(row_maximum);
    __m512 sum = _mm512_setzero_ps();
    uint16_t* w = weights ? weights + r * ld_w : nullptr;
    for (int64_t c = 0; c < t.cols; c += kLanes) {
      const __mmask16 k = Tail(t.cols, c);
      const __m512 x = ExpNonPositive(_mm512_sub_ps(_mm512_maskz_loadu_ps(k, row + c), max));
      if (w) {
        _mm256_mask_storeu_epi16(w + c, k, ToBf16(x));
      } else {
        _mm512_mask_storeu_ps(row + c, k, x);
      }
      sum = _mm512_mask_add_ps(sum, k, sum, x);
    }
    if (row_max) row_max[r] = row_maximum;
    inv_sum[r] = 1.0f / _mm512_reduce_add_ps(sum);
  }
}

SRPOSE_AVX512 void Weights(const ScoreTile& t, const float* row_max, const float* inv_sum, float* p,
                           int64_t ld_p) {
  for (int64_t r = 0; r < t.rows; ++r) {
    const __m512 max = _mm512_set1_ps(row_max[r]), scale = _mm512_set1_ps(inv_sum[r]);
    for (int64_t c = 0; c < t.cols; c += kLanes) {
      const __mmask16 k = Tail(t.cols, c);
      const __m512 x = ExpNonPositive(_mm512_sub_ps(MaskedScores(t, r, c, k), max));
      _mm512_mask_storeu_ps(p + r * ld_p + c, k, _mm512_mul_ps(x, scale));
    }
  }
}

SRPOSE_AVX512 void ScoreGradients(const ScoreTile& t, const float* p, int64_t ld_p, const float* d,
                                  float* dp, int64_t ld_dp, float* dprior, int64_t ld_dprior) {
  for (int64_t r = 0; r < t.rows; ++r) {
    const __m512 dr = _mm512_set1_ps(d[r]);
    float* g_row = dp + r * ld_dp;
    for (int64_t c = 0; c < t.cols; c += kLanes) {
      const __mmask16 k = Tail(t.cols, c);
      __m512 g = _mm512_mul_ps(_mm512_sub_ps(_mm512_maskz_loadu_ps(k, g_row + c), dr),
                               _mm512_maskz_loadu_ps(k, p + r * ld_p + c));
      if (t.keep) g = _mm512_mul_ps(g, _mm512_maskz_loadu_ps(k, t.keep + c));
      if (dprior) {
        float* out = dprior + r * ld_dprior + c;
        const __m512 raw = _mm512_maskz_loadu_ps(k, t.raw + r * t.ld_raw + c);
        _mm512_mask_storeu_ps(out, k, _mm512_fmadd_ps(g, raw, _mm512_maskz_loadu_ps(k, out)));
      }
      if (t.prior) g = _mm512_mul_ps(g, _mm512_maskz_loadu_ps(k, t.prior + r * t.ld_prior + c));
      _mm512_mask_storeu_ps(g_row + c, k, g);
    }
  }
}

ScoreTile InPlace(float* s, int64_t ld_s, const float* prior, int64_t ld_p, const float* bias,
                  int64_t rows, int64_t cols) {
  ScoreTile t;
  t.rows = rows;
  t.cols = cols;
  t.raw = s;
  t.ld_raw = ld_s;
  t.prior = prior;
  t.ld_prior = ld_p;
  t.bias = bias;
  return t;
}

void CheckAvx512(const char* what) {
  SRPOSE_CHECK(HasSoftmaxRows(), what, " needs AVX-512 (F, CD, BW, DQ, VL)");
}

}  // namespace

bool HasSoftmaxRows() {
  static const bool avx512 = CpuProfileAllowsAvx512();
  return avx512;
}

void SoftmaxRows(float* s, int64_t ld_s, const float* prior, int64_t ld_p, const float* bias,
                 int64_t rows, int64_t cols, float* inv_sum) {
  CheckAvx512("SoftmaxRows");
  Rows(InPlace(s, ld_s, prior, ld_p, bias, rows, cols), s, ld_s, nullptr, 0, nullptr, inv_sum);
}

void Bf16SoftmaxRows(float* s, int64_t ld_s, const float* prior, int64_t ld_p, const float* bias,
                     int64_t rows, int64_t cols, uint16_t* weights, int64_t ld_w, float* inv_sum) {
  CheckAvx512("Bf16SoftmaxRows");
  Rows(InPlace(s, ld_s, prior, ld_p, bias, rows, cols), s, ld_s, weights, ld_w, nullptr, inv_sum);
}

void TileSoftmax(const ScoreTile& t, float* e, int64_t ld_e, float* row_max, float* inv_sum) {
  CheckAvx512("TileSoftmax");
  Rows(t, e, ld_e, nullptr, 0, row_max, inv_sum);
}

void TileWeights(const ScoreTile& t, const float* row_max, const float* inv_sum, float* p,
                 int64_t ld_p) {
  CheckAvx512("TileWeights");
  Weights(t, row_max, inv_sum, p, ld_p);
}

void TileScoreGradients(const ScoreTile& t, const float* p, int64_t ld_p, const float* d, float* dp,
                        int64_t ld_dp, float* dprior, int64_t ld_dprior) {
  CheckAvx512("TileScoreGradients");
  ScoreGradients(t, p, ld_p, d, dp, ld_dp, dprior, ld_dprior);
}

}  // namespace srpose

#pragma GCC diagnostic pop
