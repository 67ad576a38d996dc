// The passes of softmax_rows.cc over one ISA's vectors: included once per ISA, inside that
// ISA's `#pragma GCC target` region and namespace, after its struct V (the vector type F,
// the tail mask type Mask, kLanes lanes, and the operations used below).

// exp(x) for x <= 0: 2^n exp(r) with n = round(x log2 e) and |r| <= ln 2 / 2 (x clamped at
// V::kExpFloor), exp(r) by its Taylor polynomial.
inline V::F ExpNonPositive(V::F x) {
  const V::F clamped = V::Max(x, V::Set(V::kExpFloor));
  const V::F n = V::Round(V::Mul(clamped, V::Set(kLog2e)));
  V::F r = V::Fnmadd(n, V::Set(kLn2High), clamped);
  r = V::Fnmadd(n, V::Set(kLn2Low), r);
  V::F p = V::Set(1.0f / 720);
  for (const float c : kTaylor) p = V::Fmadd(p, r, V::Set(c));
  return V::Ldexp(p, n, x);
}

// The masked scores of row r at columns [c, c + kLanes) (lanes beyond k are 0).
inline V::F MaskedScores(const ScoreTile& t, int64_t r, int64_t c, V::Mask k) {
  V::F x = V::Load(k, t.raw + r * t.ld_raw + c);
  if (t.prior) x = V::Mul(x, V::Load(k, t.prior + r * t.ld_prior + c));
  if (t.keep) x = V::Mul(x, V::Load(k, t.keep + c));
  if (t.bias) x = V::Add(x, V::Load(k, t.bias + c));
  return x;
}

// Pass 1 writes the masked scores to e and takes the maximum; pass 2 writes exp(e - max) over
// e (weights null) or into the bf16 weights, and sums it.
void Rows(const ScoreTile& t, float* e, int64_t ld_e, uint16_t* weights, int64_t ld_w,
          float* row_max, float* inv_sum) {
  const V::F lowest = V::Set(-std::numeric_limits<float>::infinity());
  for (int64_t r = 0; r < t.rows; ++r) {
    float* row = e + r * ld_e;
    V::F m = lowest;
    for (int64_t c = 0; c < t.cols; c += V::kLanes) {
      const V::Mask k = V::Tail(t.cols, c);
      const V::F x = MaskedScores(t, r, c, k);
      V::Store(k, row + c, x);
      m = V::MaxIn(m, k, x);
    }
    const float row_maximum = V::ReduceMax(m);
    const V::F max = V::Set(row_maximum);
    V::F sum = V::Set(0.0f);
    uint16_t* w = weights ? weights + r * ld_w : nullptr;
    for (int64_t c = 0; c < t.cols; c += V::kLanes) {
      const V::Mask k = V::Tail(t.cols, c);
      const V::F x = ExpNonPositive(V::Sub(V::Load(k, row + c), max));
      if (w) {
        V::StoreBf16(k, std::min(V::kLanes, t.cols - c), w + c, x);
      } else {
        V::Store(k, row + c, x);
      }
      sum = V::AddIn(sum, k, x);
    }
    if (row_max) row_max[r] = row_maximum;
    inv_sum[r] = 1.0f / V::ReduceAdd(sum);
  }
}

// p = exp(score - max) / sum, and its bf16 copy into p16 where given.
void Weights(const ScoreTile& t, const float* row_max, const float* inv_sum, float* p,
             int64_t ld_p, uint16_t* p16, int64_t ld_p16) {
  for (int64_t r = 0; r < t.rows; ++r) {
    const V::F max = V::Set(row_max[r]), scale = V::Set(inv_sum[r]);
    for (int64_t c = 0; c < t.cols; c += V::kLanes) {
      const V::Mask k = V::Tail(t.cols, c);
      const V::F x = V::Mul(ExpNonPositive(V::Sub(MaskedScores(t, r, c, k), max)), scale);
      V::Store(k, p + r * ld_p + c, x);
      if (p16) V::StoreBf16(k, std::min(V::kLanes, t.cols - c), p16 + r * ld_p16 + c, x);
    }
  }
}

// g over dp, or rounded into g16 where given.
void ScoreGradients(const ScoreTile& t, const float* p, int64_t ld_p, const float* d, float* dp,
                    int64_t ld_dp, float* dprior, int64_t ld_dprior, uint16_t* g16,
                    int64_t ld_g16) {
  for (int64_t r = 0; r < t.rows; ++r) {
    const V::F dr = V::Set(d[r]);
    float* g_row = dp + r * ld_dp;
    for (int64_t c = 0; c < t.cols; c += V::kLanes) {
      const V::Mask k = V::Tail(t.cols, c);
      V::F g = V::Mul(V::Sub(V::Load(k, g_row + c), dr), V::Load(k, p + r * ld_p + c));
      if (t.keep) g = V::Mul(g, V::Load(k, t.keep + c));
      if (dprior) {
        float* out = dprior + r * ld_dprior + c;
        V::Store(k, out, V::Fmadd(g, V::Load(k, t.raw + r * t.ld_raw + c), V::Load(k, out)));
      }
      if (t.prior) g = V::Mul(g, V::Load(k, t.prior + r * t.ld_prior + c));
      if (g16) {
        V::StoreBf16(k, std::min(V::kLanes, t.cols - c), g16 + r * ld_g16 + c, g);
      } else {
        V::Store(k, g_row + c, g);
      }
    }
  }
}
