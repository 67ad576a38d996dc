// The model's vectorised row passes: the softmaxes of softmax_rows.h and the LayerNorm + GELU
// of norm_gelu.h, each one source (softmax_rows_passes.inc, norm_gelu_passes.inc) compiled
// for AVX-512 and for AVX2 + FMA.
#include <immintrin.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "srpose/core/cpu_profile.h"
#include "srpose/core/error.h"
#include "srpose/model/norm_gelu.h"
#include "srpose/model/softmax_rows.h"

// GCC 12 warns that the reductions' and roundings' own _mm512_undefined_*() placeholders may
// be used uninitialised once inlined (a false positive of its intrinsics headers).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

namespace srpose {
namespace {

// The same passes (the two .inc files) compiled for AVX-512 and for AVX2 + FMA, each
// over its struct V. Both compute exp(x) for x <= 0 as 2^n exp(r), n = round(x log2 e),
// |r| <= ln 2 / 2, exp(r) by its Taylor polynomial of degree 6 (relative error below 2e-7,
// under bf16's 2^-9 by far), and 0 where expf's result is subnormal or 0 (AVX-512 from -104,
// AVX2 from -87): against a row sum of at least 1 those terms are below any float32 ulp.
constexpr float kLog2e = 1.44269504f, kLn2High = 0.693359375f, kLn2Low = -2.12194440e-4f;
constexpr float kTaylor[] = {1.0f / 120, 1.0f / 24, 1.0f / 6, 0.5f, 1.0f, 1.0f};
constexpr float kSqrtHalf = 0.707106781f, kInvSqrt2Pi = 0.398942280f;

#pragma GCC push_options
#pragma GCC target("avx512f,avx512cd,avx512bw,avx512dq,avx512vl")
namespace avx512 {
struct V {
  using F = __m512;
  using Mask = __mmask16;
  static constexpr int64_t kLanes = 16;
  static Mask Tail(int64_t cols, int64_t c) {
    return cols - c >= kLanes ? 0xffff : static_cast<Mask>((1u << (cols - c)) - 1);
  }
  static F Load(Mask k, const float* p) { return _mm512_maskz_loadu_ps(k, p); }
  static void Store(Mask k, float* p, F x) { _mm512_mask_storeu_ps(p, k, x); }
  static F Set(float x) { return _mm512_set1_ps(x); }
  static F Add(F a, F b) { return _mm512_add_ps(a, b); }
  static F Sub(F a, F b) { return _mm512_sub_ps(a, b); }
  static F Mul(F a, F b) { return _mm512_mul_ps(a, b); }
  static F Fmadd(F a, F b, F c) { return _mm512_fmadd_ps(a, b, c); }
  static F MaxIn(F m, Mask k, F x) { return _mm512_mask_max_ps(m, k, m, x); }
  static F AddIn(F s, Mask k, F x) { return _mm512_mask_add_ps(s, k, s, x); }
  static float ReduceMax(F x) { return _mm512_reduce_max_ps(x); }
  static float ReduceAdd(F x) { return _mm512_reduce_add_ps(x); }
  static constexpr float kExpFloor = -104.0f;
  static F Max(F a, F b) { return _mm512_max_ps(a, b); }
  static F Round(F x) {
    return _mm512_roundscale_ps(x, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  }
  static F Fnmadd(F a, F b, F c) { return _mm512_fnmadd_ps(a, b, c); }
  static F Div(F a, F b) { return _mm512_div_ps(a, b); }
  static F Abs(F x) { return _mm512_abs_ps(x); }
  // |magnitude| with the sign of x.
  static F CopySign(F magnitude, F x) {
    const F sign = _mm512_set1_ps(-0.0f);
    return _mm512_or_ps(_mm512_andnot_ps(sign, magnitude), _mm512_and_ps(sign, x));
  }
  // p 2^n (scalef takes any n: below the floor the result is already 0).
  static F Ldexp(F p, F n, F) { return _mm512_scalef_ps(p, n); }
  // float32 -> bf16, round to nearest even (finite inputs), the first n lanes.
  static void StoreBf16(Mask k, int64_t, uint16_t* p, F x) {
    const __m512i bits = _mm512_castps_si512(x);
    const __m512i odd = _mm512_and_si512(_mm512_srli_epi32(bits, 16), _mm512_set1_epi32(1));
    const __m512i rounded =
        _mm512_add_epi32(bits, _mm512_add_epi32(odd, _mm512_set1_epi32(0x7fff)));
    _mm256_mask_storeu_epi16(p, k, _mm512_cvtepi32_epi16(_mm512_srli_epi32(rounded, 16)));
  }
};
#include "softmax_rows_passes.inc"
// After the softmax passes: the GELU takes their exponential.
#include "norm_gelu_passes.inc"
}  // namespace avx512
#pragma GCC pop_options

#pragma GCC push_options
#pragma GCC target("avx2,fma")
namespace avx2 {
struct V {
  using F = __m256;
  // The tail's lanes; full vectors take plain loads and stores (AMD's masked stores are
  // microcoded, several times slower).
  struct Mask {
    __m256i lanes;
    bool full;
  };
  static constexpr int64_t kLanes = 8;
  static Mask Tail(int64_t cols, int64_t c) {
    const auto n = static_cast<int>(std::min(kLanes, cols - c));
    return {_mm256_cmpgt_epi32(_mm256_set1_epi32(n), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7)),
            n == kLanes};
  }
  static F Load(Mask k, const float* p) {
    return k.full ? _mm256_loadu_ps(p) : _mm256_maskload_ps(p, k.lanes);
  }
  static void Store(Mask k, float* p, F x) {
    k.full ? _mm256_storeu_ps(p, x) : _mm256_maskstore_ps(p, k.lanes, x);
  }
  static F Set(float x) { return _mm256_set1_ps(x); }
  static F Add(F a, F b) { return _mm256_add_ps(a, b); }
  static F Sub(F a, F b) { return _mm256_sub_ps(a, b); }
  static F Mul(F a, F b) { return _mm256_mul_ps(a, b); }
  static F Fmadd(F a, F b, F c) { return _mm256_fmadd_ps(a, b, c); }
  static F MaxIn(F m, Mask k, F x) {
    const F max = _mm256_max_ps(m, x);
    return k.full ? max : _mm256_blendv_ps(m, max, _mm256_castsi256_ps(k.lanes));
  }
  static F AddIn(F s, Mask k, F x) {
    return Add(s, k.full ? x : _mm256_and_ps(x, _mm256_castsi256_ps(k.lanes)));
  }
  static float ReduceMax(F x) {
    __m128 m = _mm_max_ps(_mm256_castps256_ps128(x), _mm256_extractf128_ps(x, 1));
    m = _mm_max_ps(m, _mm_movehl_ps(m, m));
    return _mm_cvtss_f32(_mm_max_ss(m, _mm_shuffle_ps(m, m, 1)));
  }
  static float ReduceAdd(F x) {
    __m128 s = _mm_add_ps(_mm256_castps256_ps128(x), _mm256_extractf128_ps(x, 1));
    s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    return _mm_cvtss_f32(_mm_add_ss(s, _mm_shuffle_ps(s, s, 1)));
  }
  static constexpr float kExpFloor = -87.0f;  // 2^n stays a normal float
  static F Max(F a, F b) { return _mm256_max_ps(a, b); }
  static F Round(F x) { return _mm256_round_ps(x, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC); }
  static F Fnmadd(F a, F b, F c) { return _mm256_fnmadd_ps(a, b, c); }
  static F Div(F a, F b) { return _mm256_div_ps(a, b); }
  static F Abs(F x) { return _mm256_andnot_ps(_mm256_set1_ps(-0.0f), x); }
  // |magnitude| with the sign of x.
  static F CopySign(F magnitude, F x) {
    const F sign = _mm256_set1_ps(-0.0f);
    return _mm256_or_ps(_mm256_andnot_ps(sign, magnitude), _mm256_and_ps(sign, x));
  }
  // p 2^n through the exponent bits, 0 where x is below the floor.
  static F Ldexp(F p, F n, F x) {
    const __m256i two_n =
        _mm256_slli_epi32(_mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127)), 23);
    return _mm256_andnot_ps(_mm256_cmp_ps(x, Set(kExpFloor), _CMP_LT_OQ),
                            Mul(p, _mm256_castsi256_ps(two_n)));
  }
  static void StoreBf16(Mask, int64_t n, uint16_t* p, F x) {
    const __m256i bits = _mm256_castps_si256(x);
    const __m256i odd = _mm256_and_si256(_mm256_srli_epi32(bits, 16), _mm256_set1_epi32(1));
    const __m256i rounded =
        _mm256_add_epi32(bits, _mm256_add_epi32(odd, _mm256_set1_epi32(0x7fff)));
    const __m256i high = _mm256_srli_epi32(rounded, 16);
    // packus interleaves 128-bit lanes: 64-bit words 0 and 2 hold lanes 0-3 and 4-7.
    const __m256i packed = _mm256_permute4x64_epi64(_mm256_packus_epi32(high, high), 0x08);
    alignas(16) uint16_t lanes[8];
    _mm_store_si128(reinterpret_cast<__m128i*>(lanes), _mm256_castsi256_si128(packed));
    std::memcpy(p, lanes, static_cast<size_t>(n) * sizeof(uint16_t));
  }
};
#include "softmax_rows_passes.inc"
// After the softmax passes: the GELU takes their exponential.
#include "norm_gelu_passes.inc"
}  // namespace avx2
#pragma GCC pop_options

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

bool Avx512() {
  static const bool avx512 = CpuProfileAllowsAvx512();
  return avx512;
}

bool Avx2() {
  static const bool avx2 = CpuHasAvx2Fma();
  return avx2;
}

// One ISA's passes.
struct Passes {
  decltype(&avx512::Rows) rows;
  decltype(&avx512::Weights) weights;
  decltype(&avx512::ScoreGradients) score_gradients;
  decltype(&avx512::NormGelu) norm_gelu;
  decltype(&avx512::NormGeluGrad) norm_gelu_grad;
};

// The passes this CPU runs (what: the entry point refused where it has neither ISA).
const Passes& Isa(const char* what) {
  static const Passes wide{avx512::Rows, avx512::Weights, avx512::ScoreGradients, avx512::NormGelu,
                           avx512::NormGeluGrad};
  static const Passes narrow{avx2::Rows, avx2::Weights, avx2::ScoreGradients, avx2::NormGelu,
                             avx2::NormGeluGrad};
  SRPOSE_CHECK(HasSoftmaxRows(), what, " needs AVX2 and FMA, or AVX-512 (F, CD, BW, DQ, VL)");
  return Avx512() ? wide : narrow;
}

}  // namespace

bool HasSoftmaxRows() { return Avx512() || Avx2(); }

bool SoftmaxRowsRunAvx512() { return Avx512(); }

void SoftmaxRows(float* s, int64_t ld_s, const float* prior, int64_t ld_p, const float* bias,
                 int64_t rows, int64_t cols, float* inv_sum) {
  const ScoreTile t = InPlace(s, ld_s, prior, ld_p, bias, rows, cols);
  Isa("SoftmaxRows").rows(t, s, ld_s, nullptr, 0, nullptr, inv_sum);
}

void Bf16SoftmaxRows(float* s, int64_t ld_s, const float* prior, int64_t ld_p, const float* bias,
                     int64_t rows, int64_t cols, uint16_t* weights, int64_t ld_w, float* inv_sum) {
  const ScoreTile t = InPlace(s, ld_s, prior, ld_p, bias, rows, cols);
  Isa("Bf16SoftmaxRows").rows(t, s, ld_s, weights, ld_w, nullptr, inv_sum);
}

void TileSoftmax(const ScoreTile& t, float* e, int64_t ld_e, float* row_max, float* inv_sum,
                 uint16_t* weights, int64_t ld_w) {
  Isa("TileSoftmax").rows(t, e, ld_e, weights, ld_w, row_max, inv_sum);
}

void TileWeights(const ScoreTile& t, const float* row_max, const float* inv_sum, float* p,
                 int64_t ld_p, uint16_t* p16, int64_t ld_p16) {
  Isa("TileWeights").weights(t, row_max, inv_sum, p, ld_p, p16, ld_p16);
}

void TileScoreGradients(const ScoreTile& t, const float* p, int64_t ld_p, const float* d, float* dp,
                        int64_t ld_dp, float* dprior, int64_t ld_dprior, uint16_t* g16,
                        int64_t ld_g16) {
  Isa("TileScoreGradients")
      .score_gradients(t, p, ld_p, d, dp, ld_dp, dprior, ld_dprior, g16, ld_g16);
}

bool HasNormGeluRows() { return HasSoftmaxRows(); }

void NormGeluForward(const NormGeluRows& n, float eps, float* y, int64_t ld_y, uint16_t* y16,
                     int64_t ld_y16, float* mean, float* rstd) {
  Isa("NormGeluForward").norm_gelu(n, eps, y, ld_y, y16, ld_y16, mean, rstd);
}

void NormGeluBackward(const NormGeluRows& n, const float* mean, const float* rstd, const float* dy,
                      int64_t ld_dy, float* dh, int64_t ld_dh, uint16_t* dh16, int64_t ld_dh16,
                      float* dgamma, float* dbeta, float* dsum) {
  Isa("NormGeluBackward")
      .norm_gelu_grad(n, mean, rstd, dy, ld_dy, dh, ld_dh, dh16, ld_dh16, dgamma, dbeta, dsum);
}

}  // namespace srpose

#pragma GCC diagnostic pop
