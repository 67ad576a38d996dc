// The LayerNorm + GELU passes of row_passes.cc over one ISA's vectors (norm_gelu.h): included
// once per ISA after softmax_rows_passes.inc (ExpNonPositive), inside that ISA's
// `#pragma GCC target` region and namespace.

// erf(x / sqrt 2) from e = exp(-x^2 / 2), by Abramowitz and Stegun 7.1.26 (absolute error
// below 1.5e-7, the formula ATen's vectorised erf takes): 1 - t P(t) e with
// t = 1 / (1 + 0.3275911 |x| / sqrt 2), odd in x.
inline V::F ErfOverSqrt2(V::F x, V::F e) {
  const V::F u = V::Mul(V::Abs(x), V::Set(kSqrtHalf));
  const V::F t = V::Div(V::Set(1.0f), V::Fmadd(u, V::Set(0.3275911f), V::Set(1.0f)));
  V::F p = V::Set(1.061405429f);
  for (const float c : {-1.453152027f, 1.421413741f, -0.284496736f, 0.254829592f}) {
    p = V::Fmadd(p, t, V::Set(c));
  }
  return V::CopySign(V::Fnmadd(V::Mul(t, p), e, V::Set(1.0f)), x);
}

// exp(-a^2 / 2), the Gaussian's shape at a.
inline V::F HalfSquareExp(V::F a) {
  return ExpNonPositive(V::Mul(V::Mul(a, a), V::Set(-0.5f)));
}

// The row's mean and 1 / sqrt(variance + eps) (two passes: no cancellation).
inline void RowMoments(const float* row, int64_t width, float eps, float* mean, float* rstd) {
  V::F sum = V::Set(0.0f);
  for (int64_t c = 0; c < width; c += V::kLanes) {
    const V::Mask k = V::Tail(width, c);
    sum = V::AddIn(sum, k, V::Load(k, row + c));
  }
  const float mu = V::ReduceAdd(sum) / static_cast<float>(width);
  V::F squares = V::Set(0.0f);
  for (int64_t c = 0; c < width; c += V::kLanes) {
    const V::Mask k = V::Tail(width, c);
    const V::F d = V::Sub(V::Load(k, row + c), V::Set(mu));
    squares = V::AddIn(squares, k, V::Mul(d, d));
  }
  *mean = mu;
  *rstd = 1.0f / std::sqrt(V::ReduceAdd(squares) / static_cast<float>(width) + eps);
}

// y = gelu(gamma z + beta), z = (h - mean) rstd, per row; into y (float32) or y16 (bf16).
void NormGelu(const NormGeluRows& n, float eps, float* y, int64_t ld_y, uint16_t* y16,
              int64_t ld_y16, float* mean, float* rstd) {
  for (int64_t r = 0; r < n.rows; ++r) {
    const float* row = n.h + r * n.ld_h;
    RowMoments(row, n.width, eps, mean + r, rstd + r);
    const V::F mu = V::Set(mean[r]), rs = V::Set(rstd[r]);
    for (int64_t c = 0; c < n.width; c += V::kLanes) {
      const V::Mask k = V::Tail(n.width, c);
      const V::F z = V::Mul(V::Sub(V::Load(k, row + c), mu), rs);
      const V::F a = V::Fmadd(z, V::Load(k, n.gamma + c), V::Load(k, n.beta + c));
      const V::F half_a = V::Mul(a, V::Set(0.5f));
      const V::F out = V::Fmadd(half_a, ErfOverSqrt2(a, HalfSquareExp(a)), half_a);
      if (y16) {
        V::StoreBf16(k, std::min(V::kLanes, n.width - c), y16 + r * ld_y16 + c, out);
      } else {
        V::Store(k, y + r * ld_y + c, out);
      }
    }
  }
}

// acc[c, c + lanes) += x.
inline void Accumulate(V::Mask k, float* acc, V::F x) {
  V::Store(k, acc, V::Add(V::Load(k, acc), x));
}

// Backward of NormGelu from dy: dh into dh (float32) or dh16 (bf16, dh then a [width]
// scratch, ld_dh 0), and dgamma, dbeta and dsum (the sum of dh) accumulated per column.
void NormGeluGrad(const NormGeluRows& n, const float* mean, const float* rstd, const float* dy,
                  int64_t ld_dy, float* dh, int64_t ld_dh, uint16_t* dh16, int64_t ld_dh16,
                  float* dgamma, float* dbeta, float* dsum) {
  const float inv_width = 1.0f / static_cast<float>(n.width);
  for (int64_t r = 0; r < n.rows; ++r) {
    const float* row = n.h + r * n.ld_h;
    float* g_row = dh + r * ld_dh;
    const V::F mu = V::Set(mean[r]), rs = V::Set(rstd[r]);
    // g = dy gelu'(a) gamma, gelu'(a) = Phi(a) + a phi(a); and the sums of g and g z.
    V::F sum_g = V::Set(0.0f), sum_gz = V::Set(0.0f);
    for (int64_t c = 0; c < n.width; c += V::kLanes) {
      const V::Mask k = V::Tail(n.width, c);
      const V::F z = V::Mul(V::Sub(V::Load(k, row + c), mu), rs);
      const V::F gamma = V::Load(k, n.gamma + c);
      const V::F a = V::Fmadd(z, gamma, V::Load(k, n.beta + c));
      const V::F e = HalfSquareExp(a);
      const V::F cdf = V::Fmadd(ErfOverSqrt2(a, e), V::Set(0.5f), V::Set(0.5f));
      const V::F slope = V::Fmadd(V::Mul(a, e), V::Set(kInvSqrt2Pi), cdf);
      const V::F da = V::Mul(V::Load(k, dy + r * ld_dy + c), slope);
      Accumulate(k, dgamma + c, V::Mul(da, z));
      Accumulate(k, dbeta + c, da);
      const V::F g = V::Mul(da, gamma);
      V::Store(k, g_row + c, g);
      sum_g = V::AddIn(sum_g, k, g);
      sum_gz = V::AddIn(sum_gz, k, V::Mul(g, z));
    }
    // dh = rstd (g - mean(g) - z mean(g z)).
    const V::F mean_g = V::Set(V::ReduceAdd(sum_g) * inv_width);
    const V::F mean_gz = V::Set(V::ReduceAdd(sum_gz) * inv_width);
    for (int64_t c = 0; c < n.width; c += V::kLanes) {
      const V::Mask k = V::Tail(n.width, c);
      const V::F z = V::Mul(V::Sub(V::Load(k, row + c), mu), rs);
      const V::F d =
          V::Mul(rs, V::Fnmadd(z, mean_gz, V::Sub(V::Load(k, g_row + c), mean_g)));
      Accumulate(k, dsum + c, d);
      if (dh16) {
        V::StoreBf16(k, std::min(V::kLanes, n.width - c), dh16 + r * ld_dh16 + c, d);
      } else {
        V::Store(k, g_row + c, d);
      }
    }
  }
}
