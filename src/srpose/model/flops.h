// FLOP count of the SRPose forward (docs/PERFORMANCE.md "FLOP count"): matrix products
// only, one multiply-add = 2 FLOPs. Softmax, LayerNorm, GELU and the residual adds are
// O(tokens x width) or O(M x N) element-wise work and are left out (they are < 1% of the
// products' FLOPs at 1024 keypoints and above, although not of the time).
#pragma once

#include <cstdint>

#include "srpose/model/options.h"

namespace srpose {

struct ForwardFlops {
  double prior = 0;       // S = cos(desc0, desc1): 2 M N D_in
  double projection = 0;  // input_proj + posenc
  double linear = 0;      // every Linear of the self and cross blocks (Wqkv, out_proj, ffn, ...)
  double attention = 0;   // q k^T, A v, a0 a1^T, attn01 b1, attn10 b0
  double heads = 0;       // rotation and translation regressors
  double total() const { return prior + projection + linear + attention + heads; }
};

// One forward of a batch of `batch` pairs with m keypoints in view 0 and n in view 1.
// options.n_layers, d_model, guidance and cross_attention are honoured.
ForwardFlops CountForwardFlops(const ModelOptions& options, int descriptor_dim, int64_t batch,
                               int64_t m, int64_t n);

// 2 m k n: the FLOPs of one [m, k] x [k, n] product.
inline double MatmulFlops(int64_t m, int64_t k, int64_t n) {
  return 2.0 * static_cast<double>(m) * static_cast<double>(k) * static_cast<double>(n);
}

}  // namespace srpose
