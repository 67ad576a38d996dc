// The fused inference's row softmax over a score tile in two passes per row (the prior, the
// mask bias and the maximum; then the exponentials and their sum), the normalisation left to
// the product with V, and the training kernel's tile passes: AVX-512 where the CPU and
// SRPOSE_CPU_PROFILE allow it, else AVX2 + FMA.
#pragma once

#include <cstdint>

namespace srpose {

// Whether this CPU runs the functions below: AVX2 and FMA, or AVX-512.
bool HasSoftmaxRows();
// Whether they run as AVX-512 (core/cpu_profile.h CpuProfileAllowsAvx512), else as AVX2.
bool SoftmaxRowsRunAvx512();

// For each of `rows` rows of `cols` float32 scores s (row stride ld_s): s = s * prior + bias
// (prior [rows, cols] with row stride ld_p, bias [cols]; either may be null), then
// e = exp(s - max) and inv_sum[r] = 1 / sum e: the softmax is e * inv_sum. e is written over
// s (SoftmaxRows) or, rounded to nearest even, to the bf16 `weights` (row stride ld_w, bf16
// as uint16_t; s keeps the masked scores). Only where HasSoftmaxRows().
void SoftmaxRows(float* s, int64_t ld_s, const float* prior, int64_t ld_p, const float* bias,
                 int64_t rows, int64_t cols, float* inv_sum);
void Bf16SoftmaxRows(float* s, int64_t ld_s, const float* prior, int64_t ld_p, const float* bias,
                     int64_t rows, int64_t cols, uint16_t* weights, int64_t ld_w, float* inv_sum);

// A score tile of the training kernel (model/fused_attention.cc): rows x cols entries, each
// matrix by its first entry and row stride, optional parts null. The masked score of entry
// (r, c) is raw * prior * keep[c] + bias[c]: keep (1 or 0) zeroes a masked_fill key before
// its bias (0 or kMaskedLogit) replaces it.
struct ScoreTile {
  int64_t rows = 0, cols = 0;
  const float* raw = nullptr;  // scale q k^T
  int64_t ld_raw = 0;
  const float* prior = nullptr;
  int64_t ld_prior = 0;
  const float* keep = nullptr;  // [cols]
  const float* bias = nullptr;  // [cols]
};

// Forward: e = exp(score - max) (row stride ld_e; e may be raw itself), row_max[r] = max and
// inv_sum[r] = 1 / sum of e. With bf16 `weights` (row stride ld_w) e goes there, rounded to
// nearest even, and e itself keeps the masked scores. Only where HasSoftmaxRows().
void TileSoftmax(const ScoreTile& t, float* e, int64_t ld_e, float* row_max, float* inv_sum,
                 uint16_t* weights = nullptr, int64_t ld_w = 0);
// Backward, from the forward's statistics: p = exp(score - row_max) inv_sum, and where p16
// is given also its bf16 copy (a product's operand: no second pass over p).
void TileWeights(const ScoreTile& t, const float* row_max, const float* inv_sum, float* p,
                 int64_t ld_p, uint16_t* p16 = nullptr, int64_t ld_p16 = 0);
// Backward: over dp [rows, cols] in place, g = (dp - d[r]) p keep, the gradient of the masked
// scores; dprior += g raw where dprior is given; then g prior (the gradient of raw), written
// over dp or, where g16 is given, rounded into g16 instead.
void TileScoreGradients(const ScoreTile& t, const float* p, int64_t ld_p, const float* d, float* dp,
                        int64_t ld_dp, float* dprior, int64_t ld_dprior, uint16_t* g16 = nullptr,
                        int64_t ld_g16 = 0);

}  // namespace srpose
