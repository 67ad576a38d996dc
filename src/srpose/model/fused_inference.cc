#include "srpose/model/fused_inference.h"

#include <torch/torch.h>

#include <algorithm>
#include <functional>
#include <vector>

#include "srpose/core/error.h"
#include "srpose/core/onednn.h"
#include "srpose/core/precision.h"
#include "srpose/core/torch_compat.h"
#include "srpose/model/norm_gelu.h"
#include "srpose/model/softmax_rows.h"

namespace srpose {

// Fused CPU inference (docs/PERFORMANCE.md). Same math as the blocks' forward above:
// - both views' tokens live in one [B, M + N, *] buffer, so every shared-weight Linear is
//   one product over all tokens;
// - Wqkv's rows are permuted (per call, a 3d x d copy) so q, k and v come out as three
//   contiguous blocks; q += e, k += e are applied in place and the 1/sqrt(dh) scale is the
//   product's alpha;
// - work is split into row blocks (projections, and out_proj + LayerNorm + GELU + ffn of a
//   block in one go, its [rows, 2d] intermediates staying in cache) and attention query
//   tiles (scores, prior, mask and softmax of a [rows, keys] tile in a per-worker buffer,
//   then one product writes the tile's context). The cross block's column softmax (attn10)
//   is the row softmax of the transposed problem: its tiles recompute a1 a0^T against the
//   transposed prior (one extra M N d product) instead of a strided softmax over M;
// - the blocks run on the model's WorkerPool (core/worker_pool.h), its workers with
//   products (oneDNN's) and ATen ops single-threaded, so no two thread pools fight over the
//   cores and no spinning thread steals them (at::parallel_for would not help here: its
//   OpenMP pragma is compiled into the caller, and srpose is built without -fopenmp).
namespace {

constexpr int64_t kTileRows = 128;   // attention query rows per tile
constexpr int64_t kBlockRows = 256;  // token rows per projection / ffn block

// One attention problem of one batch element: queries q [Lq, H dh], keys k and values v
// [Lk, H dh] (row-strided views are fine), optional prior [Lq, Lk] (multiplies the scores),
// optional key bias [Lk] (0 or kMaskedLogit), context out [Lq, H dh].
struct AttentionJob {
  torch::Tensor q, k, v, prior, bias, out;
  // bf16 GEMMs: q16 [H, Lq, dh], k16 and v16 [H, Lk, dh], each head's rows contiguous:
  // on row-strided operands LibTorch 1.13's oneDNN leaves its AMX kernels for ones 2-10x
  // slower.
  torch::Tensor q16, k16, v16;
  torch::Tensor attention;  // optional [Lq, Lk]: accumulates the head-averaged softmax
  double scale = 1.0;       // applied to q k^T inside the product
};

struct AttentionTile {
  int job;
  int64_t row0, rows;
};

}  // namespace

// State of one fused forward: the tokens of both views, view 0 first, in X [B, L, d].
struct FusedInference {
  int64_t B, M, N, L, d;
  WorkerPool* pool = nullptr;
  torch::Tensor X;                   // [B, L, d]
  torch::Tensor encoding;            // [B, L, dh] or undefined
  torch::Tensor key_bias;            // [B, L]: 0 or kMaskedLogit, or undefined (no masks)
  torch::Tensor prior;               // [B, M, N] or undefined
  torch::Tensor prior_t;             // [B, N, M]
  torch::Tensor qkv;                 // [B, L, 3d] projections (self: q | k | v, cross: a | b)
  torch::Tensor ctx;                 // [B, L, d] attention context
  torch::Tensor ffn_in, ffn_hidden;  // [workers, kBlockRows, 2d] ffn rows (contiguous)
  torch::Tensor ffn_mean, ffn_rstd;  // [workers, kBlockRows, 1] LayerNorm statistics
  torch::Tensor scores;              // [workers, kTileRows * max(M, N)] score tiles
  // bf16 GEMM operands (CPU autocast): everything else stays float32 (residual stream,
  // softmax, LayerNorm, GELU). The products accumulate in float32 straight into their
  // float32 outputs through oneDNN's bf16 GEMM (float32 biases), or, where the loaded oneDNN
  // lacks it, go through LibTorch's bf16 mm and are rounded to bf16 as autocast's are.
  torch::ScalarType gemm = torch::kFloat32;
  bool onednn = false;                      // oneDNN's GEMM for the products' dtype
  torch::Tensor heads16;                    // [3, B L d] storage of the three below
  torch::Tensor q_heads, k_heads, v_heads;  // [B, H, L, dh] views: qkv's columns by head
  torch::Tensor a16;                        // [workers, kBlockRows * 3d] a block's operand
  torch::Tensor s16;        // [workers, kTileRows * max(M, N)] a tile's weights (and scores)
  torch::Tensor o16, c16;   // without oneDNN's GEMM: a block's product, a tile's context
  torch::Tensor inv_sum;    // [workers, kTileRows]: 1 / a tile's softmax row sums
  bool row_passes = false;  // the vectorised row passes run (softmax_rows.h, norm_gelu.h)

  bool Bf16() const { return gemm == torch::kBFloat16; }
  torch::Tensor Operand(const torch::Tensor& t) const { return Bf16() ? t.to(gemm) : t; }
  torch::Tensor BiasOperand(const torch::Tensor& t) const { return onednn ? t : Operand(t); }

  // out = alpha a b, or += (`accumulate`), through oneDNN's GEMM (float32 or bf16 operands);
  // false without it.
  bool Gemm(torch::Tensor out, const torch::Tensor& a, const torch::Tensor& b, double alpha,
            bool accumulate) const {
    if (!onednn) return false;
    SRPOSE_CHECK(OneDnnGemmInto(out, a, b, alpha, accumulate),
                 "fused inference: oneDNN's GEMM refused a product's layout");
    return true;
  }
  static torch::Tensor Slot(const torch::Tensor& buffer, int worker, int64_t rows, int64_t cols) {
    return buffer[worker].narrow(0, 0, rows * cols).view({rows, cols});
  }

  // out = a wt + bias, or out += a wt + bias (`accumulate`), for one row block on `worker`;
  // bf16 operands take a's bf16 copy.
  void Linear(torch::Tensor out, const torch::Tensor& bias, const torch::Tensor& a,
              const torch::Tensor& wt, int worker, bool accumulate) {
    if (!Bf16()) {
      if (Gemm(out, a, wt, 1, accumulate)) {
        out.add_(bias);
      } else if (accumulate) {
        out.addmm_(a, wt).add_(bias);
      } else {
        at::addmm_out(out, bias, a, wt);
      }
      return;
    }
    auto a_16 = Slot(a16, worker, a.size(0), a.size(1));
    a_16.copy_(a);
    Bf16Linear(out, bias, a_16, wt, worker, accumulate);
  }

  // Linear's bf16 half, from a's bf16 copy a_16.
  void Bf16Linear(torch::Tensor out, const torch::Tensor& bias, const torch::Tensor& a_16,
                  const torch::Tensor& wt, int worker, bool accumulate) {
    if (Gemm(out, a_16, wt, 1, accumulate)) {
      out.add_(bias);
      return;
    }
    auto product = Slot(o16, worker, a_16.size(0), wt.size(1));
    at::addmm_out(product, bias, a_16, wt);
    if (accumulate) {
      out.add_(product);
    } else {
      out.copy_(product);
    }
  }

  // rows += gelu(LayerNorm(hidden)) wt + bias for one block on `worker`: the row passes write
  // the product's operand (bf16: its copy) in one go where they run, else ATen's ops over
  // `in`.
  void NormGeluLinear(torch::Tensor rows, const torch::Tensor& hidden, torch::Tensor in,
                      const torch::nn::LayerNormImpl& norm, double eps, torch::Tensor mean,
                      torch::Tensor rstd, const torch::Tensor& bias, const torch::Tensor& wt,
                      int worker) {
    if (!row_passes) {
      at::native_layer_norm_out(in, mean, rstd, hidden, {hidden.size(1)}, norm.weight, norm.bias,
                                eps);
      at::gelu_(in);
      Linear(rows, bias, in, wt, worker, true);
      return;
    }
    NormGeluRows r;
    r.h = hidden.data_ptr<float>();
    r.ld_h = hidden.stride(0);
    r.rows = hidden.size(0);
    r.width = hidden.size(1);
    r.gamma = norm.weight.data_ptr<float>();
    r.beta = norm.bias.data_ptr<float>();
    if (!Bf16()) {
      NormGeluForward(r, static_cast<float>(eps), in.data_ptr<float>(), in.stride(0), nullptr, 0,
                      mean.data_ptr<float>(), rstd.data_ptr<float>());
      Linear(rows, bias, in, wt, worker, true);
      return;
    }
    auto g16 = Slot(a16, worker, r.rows, r.width);
    NormGeluForward(r, static_cast<float>(eps), nullptr, 0,
                    reinterpret_cast<uint16_t*>(g16.data_ptr<at::BFloat16>()), r.width,
                    mean.data_ptr<float>(), rstd.data_ptr<float>());
    Bf16Linear(rows, bias, g16, wt, worker, true);
  }

  // The bf16 operands of the attention products: q_heads, k_heads and v_heads = qkv's
  // columns [q0, q0 + d), [k0, k0 + d) and [v0, v0 + d) by head (k_heads shares q_heads'
  // storage when k0 == q0, as in the cross block). bf16 only.
  void MirrorOperands(int64_t q0, int64_t k0, int64_t v0, int64_t heads) {
    if (!Bf16()) return;
    const int64_t dh = d / heads;
    const auto by_head = [&](int i) { return heads16[i].view({B, heads, L, dh}); };
    q_heads = by_head(0);
    k_heads = k0 == q0 ? q_heads : by_head(1);
    v_heads = by_head(2);
    std::vector<std::pair<torch::Tensor, int64_t>> parts = {{q_heads, q0}, {v_heads, v0}};
    if (k0 != q0) parts.emplace_back(k_heads, k0);
    const int64_t per_part = B * heads;
    pool->Run(static_cast<int64_t>(parts.size()) * per_part, [&](int64_t job, int) {
      const auto& [part, column] = parts[job / per_part];
      const int64_t b = job % per_part / heads, h = job % heads;
      part[b][h].copy_(qkv[b].narrow(1, column + h * dh, dh));
    });
  }

  int64_t Start(int view) const { return view == 0 ? 0 : M; }
  int64_t Length(int view) const { return view == 0 ? M : N; }
  torch::Tensor Rows(const torch::Tensor& t, int64_t b, int view) const {
    return t[b].narrow(0, Start(view), Length(view));
  }
  torch::Tensor Bias(int64_t b, int view) const {
    return key_bias.defined() ? Rows(key_bias, b, view) : torch::Tensor();
  }
  int64_t Blocks() const { return (B * L + kBlockRows - 1) / kBlockRows; }
  int64_t BlockRows(int64_t block) const {
    return std::min(kBlockRows, B * L - block * kBlockRows);
  }

  // out = X W^T + bias, by row blocks; then per_block(rows [begin, begin + n)) if given.
  void Project(const torch::Tensor& weight, const torch::Tensor& bias, int64_t width,
               const std::function<void(int64_t, int64_t)>& per_block) {
    const auto x = X.view({B * L, d}), wt = Operand(weight).t(), b = BiasOperand(bias);
    auto out = qkv.view({B * L, -1}).narrow(1, 0, width);
    pool->Run(Blocks(), [&](int64_t block, int worker) {
      const int64_t begin = block * kBlockRows, n = BlockRows(block);
      Linear(out.narrow(0, begin, n), b, x.narrow(0, begin, n), wt, worker, false);
      if (per_block) per_block(begin, n);
    });
  }

  // s = the scaled scores of head h of a tile, times the prior, from bf16 q and k.
  void BfScores(const AttentionJob& job, int64_t h, const AttentionTile& tile, int worker,
                torch::Tensor& s) {
    const auto q = job.q16[h].narrow(0, tile.row0, tile.rows), kt = job.k16[h].t();
    const auto prior =
        job.prior.defined() ? job.prior.narrow(0, tile.row0, tile.rows) : torch::Tensor();
    if (Gemm(s, q, kt, job.scale, false)) {
      if (prior.defined()) s.mul_(prior);
      return;
    }
    auto s_16 = Slot(s16, worker, tile.rows, s.size(1));
    at::addmm_out(s_16, s_16, q, kt, /*beta=*/0, /*alpha=*/job.scale);
    if (prior.defined()) {
      at::mul_out(s, s_16, prior);  // widened
    } else {
      s.copy_(s_16);
    }
  }

  // s = the scaled scores of head h (dh wide) of a tile from float32 q and k (no prior).
  void FloatScores(const AttentionJob& job, int64_t h, int64_t dh, const AttentionTile& tile,
                   torch::Tensor& s) const {
    const auto q = job.q.narrow(0, tile.row0, tile.rows).narrow(1, h * dh, dh);
    const auto kt = job.k.narrow(1, h * dh, dh).t();
    if (!Gemm(s, q, kt, job.scale, false)) at::addmm_out(s, s, q, kt, /*beta=*/0, job.scale);
  }
  // o = weights v for head h, float32.
  void FloatContext(const AttentionJob& job, int64_t h, const torch::Tensor& weights,
                    torch::Tensor o) const {
    const auto v = job.v.narrow(1, h * o.size(1), o.size(1));
    if (!Gemm(o, weights, v, 1, false)) at::mm_out(o, weights, v);
  }

  // Head h of a tile with the two-pass softmax: the scores' prior, bias and exponentials in
  // one go, over the scores (float32) or into the bf16 weights (bf16, oneDNN's GEMM), the
  // context scaled by the row sums after the product. False where it does not apply (then
  // the caller's plain path).
  bool AttendTwoPass(const AttentionJob& job, int64_t h, const AttentionTile& tile, int worker,
                     torch::Tensor& s, torch::Tensor o) {
    if (!row_passes || job.attention.defined() || (Bf16() && !onednn)) return false;
    const int64_t keys = s.size(1), dh = o.size(1);
    if (Bf16()) {
      Gemm(s, job.q16[h].narrow(0, tile.row0, tile.rows), job.k16[h].t(), job.scale, false);
    } else {
      FloatScores(job, h, dh, tile, s);
    }
    const auto prior =
        job.prior.defined() ? job.prior.narrow(0, tile.row0, tile.rows) : torch::Tensor();
    const float* p = prior.defined() ? prior.data_ptr<float>() : nullptr;
    const int64_t ld_p = prior.defined() ? prior.stride(0) : 0;
    const float* bias = job.bias.defined() ? job.bias.data_ptr<float>() : nullptr;
    auto scale = inv_sum[worker].narrow(0, 0, tile.rows);
    if (Bf16()) {
      auto weights = Slot(s16, worker, tile.rows, keys);
      Bf16SoftmaxRows(s.data_ptr<float>(), keys, p, ld_p, bias, tile.rows, keys,
                      reinterpret_cast<uint16_t*>(weights.data_ptr<at::BFloat16>()), keys,
                      scale.data_ptr<float>());
      Gemm(o, weights, job.v16[h], 1, false);
    } else {
      SoftmaxRows(s.data_ptr<float>(), keys, p, ld_p, bias, tile.rows, keys,
                  scale.data_ptr<float>());
      FloatContext(job, h, s, o);
    }
    o.mul_(scale.unsqueeze(1));
    return true;
  }

  void Attend(const std::vector<AttentionJob>& jobs, int64_t heads) {
    std::vector<AttentionTile> tiles;
    for (size_t j = 0; j < jobs.size(); ++j) {
      const int64_t lq = jobs[j].q.size(0);
      for (int64_t r = 0; r < lq; r += kTileRows) {
        tiles.push_back({static_cast<int>(j), r, std::min(kTileRows, lq - r)});
      }
    }
    pool->Run(static_cast<int64_t>(tiles.size()), [&](int64_t t, int worker) {
      const AttentionTile& tile = tiles[t];
      const AttentionJob& job = jobs[tile.job];
      const int64_t keys = job.k.size(0), dh = job.q.size(1) / heads;
      // Contiguous [rows, keys]: LibTorch 1.13's softmax out= writes strided outputs wrongly.
      auto s = scores[worker].narrow(0, 0, tile.rows * keys).view({tile.rows, keys});
      const auto out = job.out.narrow(0, tile.row0, tile.rows);
      for (int64_t h = 0; h < heads; ++h) {
        auto o = out.narrow(1, h * dh, dh);
        if (AttendTwoPass(job, h, tile, worker, s, o)) continue;
        if (Bf16()) {
          BfScores(job, h, tile, worker, s);
        } else {
          FloatScores(job, h, dh, tile, s);
          if (job.prior.defined()) s.mul_(job.prior.narrow(0, tile.row0, tile.rows));
        }
        if (job.bias.defined()) s.add_(job.bias);
        at::_softmax_out(s, s, 1, false);
        if (job.attention.defined()) {
          job.attention.narrow(0, tile.row0, tile.rows).add_(s, 1.0 / heads);
        }
        if (Bf16()) {
          auto weights = Slot(s16, worker, tile.rows, keys).copy_(s);
          if (!Gemm(o, weights, job.v16[h], 1, false)) {
            auto context = Slot(c16, worker, tile.rows, dh);
            at::mm_out(context, weights, job.v16[h]);
            o.copy_(context);
          }
        } else {
          FloatContext(job, h, s, o);
        }
      }
    });
  }

  // X = X + ffn([X, ctx Wo^T + bo]), by row blocks.
  void Ffn(const torch::nn::Linear& out_proj, const torch::nn::Sequential& ffn) {
    const auto& l0 = *ffn->ptr<torch::nn::LinearImpl>(0);
    const auto& norm = *ffn->ptr(1)->as<torch::nn::LayerNormImpl>();  // a subclass
    const auto& l3 = *ffn->ptr<torch::nn::LinearImpl>(3);
    const auto x = X.view({B * L, d}), c = ctx.view({B * L, d});
    const auto wo = Operand(out_proj->weight).t(), w0 = Operand(l0.weight).t(),
               w3 = Operand(l3.weight).t();
    const auto bo = BiasOperand(out_proj->bias), b0 = BiasOperand(l0.bias),
               b3 = BiasOperand(l3.bias);
    const double eps = norm.options.eps();
    pool->Run(Blocks(), [&](int64_t block, int worker) {
      const int64_t begin = block * kBlockRows, n = BlockRows(block);
      auto rows = x.narrow(0, begin, n);
      auto in = ffn_in[worker].narrow(0, 0, n), hidden = ffn_hidden[worker].narrow(0, 0, n);
      auto mean = ffn_mean[worker].narrow(0, 0, n), rstd = ffn_rstd[worker].narrow(0, 0, n);
      in.narrow(1, 0, d).copy_(rows);
      Linear(in.narrow(1, d, d), bo, c.narrow(0, begin, n), wo, worker, false);
      Linear(hidden, b0, in, w0, worker, false);
      NormGeluLinear(rows, hidden, in, norm, eps, mean, rstd, b3, w3, worker);
    });
  }

  void Self(SelfBlockImpl& block) {
    const int64_t H = block.num_heads_, dh = block.head_dim_;
    // Released rows are interleaved (h * 3dh + j * 3 + c); take them as [q | k | v] blocks
    // of feature h * dh + j.
    const auto order = torch::arange(3 * d, torch::TensorOptions().dtype(torch::kLong))
                           .view({H, dh, 3})
                           .permute({2, 0, 1})
                           .reshape({-1});
    const auto weight = block.Wqkv->weight.index_select(0, order);
    const auto bias = block.Wqkv->bias.index_select(0, order);
    const auto all = qkv.view({B * L, 3 * d});
    const auto enc = encoding.defined() ? encoding.view({B * L, 1, dh}) : torch::Tensor();
    Project(weight, bias, 3 * d, [&](int64_t begin, int64_t n) {
      if (!enc.defined()) return;
      const auto rows = all.narrow(0, begin, n);
      const auto e = enc.narrow(0, begin, n);
      rows.narrow(1, 0, d).view({n, H, dh}).add_(e);
      rows.narrow(1, d, d).view({n, H, dh}).add_(e);
    });
    MirrorOperands(0, d, 2 * d, H);
    const auto q = qkv.narrow(2, 0, d), k = qkv.narrow(2, d, d), v = qkv.narrow(2, 2 * d, d);
    std::vector<AttentionJob> jobs;
    for (int64_t b = 0; b < B; ++b) {
      for (int view = 0; view < 2; ++view) {
        AttentionJob job;
        job.q = Rows(q, b, view);
        job.k = Rows(k, b, view);
        job.v = Rows(v, b, view);
        if (Bf16()) {
          job.q16 = q_heads[b].narrow(1, Start(view), Length(view));
          job.k16 = k_heads[b].narrow(1, Start(view), Length(view));
          job.v16 = v_heads[b].narrow(1, Start(view), Length(view));
        }
        job.bias = Bias(b, view);
        job.out = Rows(ctx, b, view);
        job.scale = 1.0 / std::sqrt(double(dh));
        jobs.push_back(job);
      }
    }
    Attend(jobs, H);
    Ffn(block.out_proj, block.ffn);
  }

  void Cross(CrossBlockImpl& block, torch::Tensor* attention01) {
    const int64_t H = block.num_heads_, dh = block.head_dim_;
    // to_qk and to_v in one product: [a | b] per token, a scaled by dh^-1/4.
    const auto weight = torch::cat({block.to_qk->weight, block.to_v->weight}, 0);
    const auto bias = torch::cat({block.to_qk->bias, block.to_v->bias}, 0);
    const auto all = qkv.view({B * L, 3 * d});
    const double scale = std::pow(double(dh), -0.25);
    Project(weight, bias, 2 * d,
            [&](int64_t begin, int64_t n) { all.narrow(0, begin, n).narrow(1, 0, d).mul_(scale); });
    MirrorOperands(0, 0, d, H);
    const auto a = qkv.narrow(2, 0, d), values = qkv.narrow(2, d, d);
    if (attention01) *attention01 = torch::zeros({B, M, N}, X.options());
    std::vector<AttentionJob> jobs;
    for (int64_t b = 0; b < B; ++b) {
      for (int view = 0; view < 2; ++view) {
        const int other = 1 - view;
        AttentionJob job;
        job.q = Rows(a, b, view);
        job.k = Rows(a, b, other);
        job.v = Rows(values, b, other);
        if (Bf16()) {
          job.q16 = q_heads[b].narrow(1, Start(view), Length(view));
          job.k16 = k_heads[b].narrow(1, Start(other), Length(other));
          job.v16 = v_heads[b].narrow(1, Start(other), Length(other));
        }
        if (prior.defined()) job.prior = view == 0 ? prior[b] : prior_t[b];
        job.bias = Bias(b, other);
        job.out = Rows(ctx, b, view);
        if (attention01 && view == 0) job.attention = (*attention01)[b];
        jobs.push_back(job);
      }
    }
    Attend(jobs, H);
    Ffn(block.to_out, block.ffn);
  }
};

bool UseFusedPath(const torch::Tensor& x) {
  // float32 tokens, or bf16 ones from layers under CPU bf16 autocast (then its products
  // take bf16 operands).
  if (torch::GradMode::is_enabled() || !x.device().is_cpu()) return false;
  if (AutocastEnabled(at::kCPU)) {
    return AutocastDtype(at::kCPU) == at::kBFloat16 &&
           (x.scalar_type() == torch::kFloat32 || x.scalar_type() == torch::kBFloat16);
  }
  return x.scalar_type() == torch::kFloat32;
}

namespace {

torch::Tensor KeyBias(const torch::Tensor& mask) {
  return torch::zeros(mask.sizes(), torch::kFloat32).masked_fill_(~mask, kMaskedLogit);
}

}  // namespace

void RunFusedLayers(const std::vector<FusedLayer>& layers, int d_model, FusedTokens* t,
                    torch::Tensor* attention01, WorkerPool* pool) {
  FusedInference f;
  f.gemm = AutocastEnabled(at::kCPU) ? torch::kBFloat16 : torch::kFloat32;
  const ScopedAutocast explicit_types(AutocastState{});  // the products choose their types
  f.B = t->x0.size(0);
  f.M = t->x0.size(1);
  f.N = t->x1.size(1);
  f.L = f.M + f.N;
  f.d = d_model;
  f.X = torch::cat({t->x0, t->x1}, 1).to(torch::kFloat32);
  if (t->e0.defined()) f.encoding = torch::cat({t->e0, t->e1}, 1).to(torch::kFloat32);
  if (t->mask0.defined() || t->mask1.defined()) {
    const auto all0 = torch::ones({f.B, f.M}, torch::kBool),
               all1 = torch::ones({f.B, f.N}, torch::kBool);
    f.key_bias = KeyBias(torch::cat(
        {t->mask0.defined() ? t->mask0 : all0, t->mask1.defined() ? t->mask1 : all1}, 1));
  }
  if (t->prior.defined()) {
    f.prior = t->prior.contiguous();
    f.prior_t = t->prior.transpose(1, 2).contiguous();
  }
  const int workers = pool->size();
  f.pool = pool;
  f.qkv = torch::empty({f.B, f.L, 3 * f.d}, f.X.options());
  f.ctx = torch::empty({f.B, f.L, f.d}, f.X.options());
  f.ffn_in = torch::empty({workers, kBlockRows, 2 * f.d}, f.X.options());
  f.ffn_hidden = torch::empty({workers, kBlockRows, 2 * f.d}, f.X.options());
  f.ffn_mean = torch::empty({workers, kBlockRows, 1}, f.X.options());
  f.ffn_rstd = torch::empty({workers, kBlockRows, 1}, f.X.options());
  f.scores = torch::empty({workers, kTileRows * std::max(f.M, f.N)}, f.X.options());
  f.row_passes = HasSoftmaxRows();
  if (f.row_passes) f.inv_sum = torch::empty({workers, kTileRows}, f.X.options());
  f.onednn = f.Bf16() ? HasOneDnnBf16Gemm() : HasOneDnnSgemm();
  if (f.Bf16()) {
    const auto bf16 = f.X.options().dtype(torch::kBFloat16);
    f.heads16 = torch::empty({3, f.B * f.L * f.d}, bf16);
    f.a16 = torch::empty({workers, kBlockRows * 3 * f.d}, bf16);
    f.s16 = torch::empty({workers, kTileRows * std::max(f.M, f.N)}, bf16);
    if (!f.onednn) {
      f.o16 = torch::empty({workers, kBlockRows * 3 * f.d}, bf16);
      f.c16 = torch::empty({workers, kTileRows * f.d}, bf16);
    }
  }
  for (size_t l = 0; l < layers.size(); ++l) {
    f.Self(*layers[l].self_attn);
    if (layers[l].cross_attn) {
      f.Cross(*layers[l].cross_attn, l + 1 == layers.size() ? attention01 : nullptr);
    } else {
      f.Self(*layers[l].second_self);
    }
  }
  t->x0 = f.X.narrow(1, 0, f.M);
  t->x1 = f.X.narrow(1, f.M, f.N);
}

}  // namespace srpose
