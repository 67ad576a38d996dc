// The feed-forward network's middle, gelu(LayerNorm(h)), as one pass over each row forward
// and one backward (AVX-512, or AVX2 + FMA: HasNormGeluRows() below), instead of
// ATen's LayerNorm, GELU and the bf16 copy of the next product's operand, each a pass over
// the [tokens, 2d] activations. The exact GELU, 0.5 a (1 + erf(a / sqrt 2)), with erf by
// Abramowitz and Stegun 7.1.26 (absolute error below 1.5e-7, as ATen's vectorised erf).
#pragma once

#include <cstdint>

namespace srpose {

// Whether the passes below run here (AVX2 + FMA, or AVX-512); elsewhere they refuse.
bool HasNormGeluRows();

// Rows [0, rows) of h (row stride ld_h), `width` wide, and the LayerNorm's affine gamma and
// beta [width].
struct NormGeluRows {
  const float* h = nullptr;
  int64_t ld_h = 0, rows = 0, width = 0;
  const float* gamma = nullptr;
  const float* beta = nullptr;
};

// y = gelu(gamma (h - mean) rstd + beta) into y (float32, row stride ld_y) or, where y16 is
// given, into y16 (bf16, round to nearest even) instead; mean and 1 / sqrt(var + eps) of
// each row into mean and rstd [rows].
void NormGeluForward(const NormGeluRows& n, float eps, float* y, int64_t ld_y, uint16_t* y16,
                     int64_t ld_y16, float* mean, float* rstd);

// The gradient of h from dy (float32) and the forward's mean and rstd: into dh (float32) or,
// where dh16 is given, into dh16 (bf16) instead, dh then being a [width] float32 scratch
// (ld_dh 0). Adds each column's gradient of gamma and beta, and its sum of dh, into
// dgamma, dbeta and dsum [width].
void NormGeluBackward(const NormGeluRows& n, const float* mean, const float* rstd, const float* dy,
                      int64_t ld_dy, float* dh, int64_t ld_dh, uint16_t* dh16, int64_t ld_dh16,
                      float* dgamma, float* dbeta, float* dsum);

}  // namespace srpose
