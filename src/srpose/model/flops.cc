#include "srpose/model/flops.h"

namespace srpose {
namespace {

// Linear layers of one self block on t tokens: Wqkv d->3d, out_proj d->d, ffn 2d->2d->d.
double SelfLinear(double t, double d) { return 2 * t * d * (3 * d + d + 4 * d + 2 * d); }

// Attention products of one self block on t tokens: q k^T and A v, d = heads x dh.
double SelfAttention(double t, double d) { return 2 * (2 * t * t * d); }

}  // namespace

ForwardFlops CountForwardFlops(const ModelOptions& o, int descriptor_dim, int64_t batch, int64_t m,
                               int64_t n) {
  const double d = o.d_model, dh = o.head_dim(), M = static_cast<double>(m),
               N = static_cast<double>(n), D = descriptor_dim;
  ForwardFlops f;
  if (o.guidance || o.object_task()) f.prior = MatmulFlops(m, descriptor_dim, n);
  if (descriptor_dim != o.d_model) f.projection += 2 * (M + N) * D * d;
  if (o.position_encoding) f.projection += 2 * (M + N) * 2 * dh;
  if (o.token_position) f.projection += 2 * (M + N) * 2 * o.d_model;
  for (int l = 0; l < o.n_layers; ++l) {
    f.linear += SelfLinear(M, d) + SelfLinear(N, d);
    f.attention += SelfAttention(M, d) + SelfAttention(N, d);
    if (o.cross_attention) {
      // to_qk, to_v, to_out d->d and ffn 2d->2d->d, on both views.
      f.linear += 2 * (M + N) * d * (d + d + d + 4 * d + 2 * d);
      // a0 a1^T, attn01 b1 and attn10 b0: three M x N x d products.
      f.attention += 3 * 2 * M * N * d;
    } else {
      f.linear += SelfLinear(M, d) + SelfLinear(N, d);
      f.attention += SelfAttention(M, d) + SelfAttention(N, d);
    }
  }
  // Two heads: 2d->d->d/2->{6,3}.
  f.heads = 2 * (2 * d * d + d * (d / 2)) + 2 * (d / 2) * (6 + 3);
  const double b = static_cast<double>(batch);
  f.prior *= b;
  f.projection *= b;
  f.linear *= b;
  f.attention *= b;
  f.heads *= b;
  return f;
}

}  // namespace srpose
