#include "srpose/model/fused_attention.h"

#include <torch/csrc/autograd/custom_function.h>
#include <torch/torch.h>

#include <algorithm>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "srpose/core/error.h"
#include "srpose/core/onednn.h"
#include "srpose/core/runtime.h"
#include "srpose/core/torch_compat.h"
#include "srpose/core/worker_pool.h"
#include "srpose/model/fused_inference.h"
#include "srpose/model/softmax_rows.h"
#include "srpose/model/task_runner.h"

namespace srpose {

using torch::autograd::AutogradContext;
using torch::autograd::variable_list;

namespace {

// A [kRows, kKeys] float32 tile is 128 KiB: it and its gradient stay in a core's L2.
constexpr int64_t kRows = 64;
constexpr int64_t kKeys = 512;
// Up to this many keys the float32 forward takes all of a row block's keys in one tile
// ([64, 4096] is 1 MiB) and its softmax in two passes (softmax_rows.h), with no running
// maximum; more keys take key blocks.
constexpr int64_t kOneTileKeys = 4096;

// LibTorch 1.13's custom functions take no undefined tensor: an absent prior or mask
// travels as an empty one.
torch::Tensor Placeholder(const torch::Tensor& t, const torch::Tensor& like) {
  return t.defined() ? t : torch::empty({0}, like.options());
}
bool Given(const torch::Tensor& t) { return t.defined() && t.numel() > 0; }

// t as a product's operand: in `dtype`, its last stride 1 (oneDNN's GEMMs read rows).
torch::Tensor ProductOperand(const torch::Tensor& t, torch::ScalarType dtype) {
  const auto cast = t.to(dtype);
  return cast.stride(-1) == 1 ? cast : cast.contiguous();
}

// out = alpha a b, or out += alpha a b (`accumulate`). float32 and bf16 operands (CPU bf16
// autocast) go through oneDNN's GEMMs into out (its kernels follow the CPU's ISA, whatever
// OpenBLAS runs); float64 ones, or without those GEMMs, through ATen, where bf16 products
// go into `scratch` (a new tensor when undefined), rounded to bf16 as autocast's products
// are, and widen into out.
void Product(torch::Tensor out, const torch::Tensor& a, const torch::Tensor& b, double alpha,
             bool accumulate, const torch::Tensor& scratch) {
  if (OneDnnGemmInto(out, a, b, alpha, accumulate)) return;
  if (a.scalar_type() != torch::kBFloat16) {
    if (accumulate) {
      out.addmm_(a, b, 1, alpha);
    } else {
      at::addmm_out(out, out, a, b, /*beta=*/0, alpha);
    }
    return;
  }
  auto product = scratch.defined()
                     ? scratch.narrow(0, 0, a.size(0) * b.size(1)).view({a.size(0), b.size(1)})
                     : torch::empty({a.size(0), b.size(1)}, a.options());
  at::mm_out(product, a, b);
  if (accumulate) {
    out.add_(product, alpha);
  } else {
    out.copy_(product);
    if (alpha != 1) out.mul_(alpha);
  }
}

// One problem's operands, batch element by batch element: q, k, v as given (strided
// views; bf16 under CPU bf16 autocast), the prior contiguous, the mask as a bias row (0 or
// kMaskedLogit) and, for kFill, a keep row (1 or 0) that zeroes the masked scores before
// the bias replaces them. Scores, statistics and gradients are in `real` (float32 for bf16
// operands).
struct Operands {
  torch::Tensor q, k, v, prior, bias, keep;
  double scale = 1.0;
  int64_t B = 0, H = 0, Lq = 0, Lk = 0, dh = 0, dv = 0;
  torch::TensorOptions real;

  Operands(const torch::Tensor& q_, const torch::Tensor& k_, const torch::Tensor& v_,
           const torch::Tensor& prior_, const torch::Tensor& key_mask, double scale_, KeyMask mode)
      : q(q_), k(k_), v(v_), scale(scale_) {
    B = q.size(0);
    H = q.size(1);
    Lq = q.size(2);
    Lk = k.size(2);
    dh = q.size(3);
    dv = v.size(3);
    real = q.options().dtype(Bf16() ? torch::kFloat32 : q.scalar_type());
    if (Given(prior_)) prior = prior_.contiguous();
    if (Given(key_mask)) {
      bias = torch::zeros({B, Lk}, real).masked_fill_(~key_mask, kMaskedLogit);
      if (mode == KeyMask::kFill) keep = key_mask.to(real.dtype());
    }
  }
  bool Bf16() const { return q.scalar_type() == torch::kBFloat16; }
  // The scores' softmax, forward and backward, in fused passes (AVX-512, float32 scores).
  bool TwoPass() const { return real.dtype() == torch::kFloat32 && HasSoftmaxRows(); }
  bool OneTileForward() const { return TwoPass() && Lk <= kOneTileKeys; }
  // Backward's row block: bf16 operands run only where the CPU has native bf16, whose cores
  // have at least 1 MiB of L2 (Zen 4 and 5, Sapphire Rapids): there 128 rows, the products
  // twice as deep.
  int64_t BackwardRows() const { return Bf16() ? 2 * kRows : kRows; }

  // The tile of rows [r0, r0 + R), keys [c0, c0 + C) of element b over `raw` (scale q k^T,
  // [R, C] rows contiguous), for softmax_rows.h.
  ScoreTile Tile(int64_t b, int64_t r0, int64_t R, int64_t c0, int64_t C,
                 const torch::Tensor& raw) const {
    ScoreTile t;
    t.rows = R;
    t.cols = C;
    t.raw = raw.data_ptr<float>();
    t.ld_raw = raw.stride(0);
    if (prior.defined()) {
      t.prior = prior.data_ptr<float>() + (b * Lq + r0) * Lk + c0;
      t.ld_prior = Lk;
    }
    if (keep.defined()) t.keep = keep.data_ptr<float>() + b * Lk + c0;
    if (bias.defined()) t.bias = bias.data_ptr<float>() + b * Lk + c0;
    return t;
  }

  // The masked scores of head h, rows [r0, r0 + R) and keys [c0, c0 + C) of element b,
  // into s; raw, when defined, receives scale q k^T before the prior. scratch: a bf16
  // product's [R, C] (bf16 operands only).
  void Scores(int64_t b, int64_t h, int64_t r0, int64_t R, int64_t c0, int64_t C, torch::Tensor& s,
              torch::Tensor& raw, const torch::Tensor& scratch) const {
    const auto qr = q[b][h].narrow(0, r0, R), kc = k[b][h].narrow(0, c0, C);
    auto& product = raw.defined() ? raw : s;
    Product(product, qr, kc.t(), scale, false, scratch);
    if (prior.defined()) {
      at::mul_out(s, product, prior[b].narrow(0, r0, R).narrow(1, c0, C));
    }
    if (keep.defined()) s.mul_(keep[b].narrow(0, c0, C));
    if (bias.defined()) s.add_(bias[b].narrow(0, c0, C));
  }
};

// Per-worker tiles: scores / weights, their gradient, the raw product (prior gradient);
// for bf16 operands also a tile's bf16 copy (a product's operand) and, where oneDNN's bf16
// GEMM is missing, a bf16 product.
struct Tiles {
  torch::Tensor s, ds, raw, block_max, correction, tile16, product16;

  Tiles(int workers, const Operands& o) {
    const int64_t keys = o.OneTileForward() ? std::max(kKeys, o.Lk) : kKeys;
    const int64_t tile = std::max(kRows * keys, o.BackwardRows() * kKeys);
    s = torch::empty({workers, tile}, o.real);
    ds = torch::empty({workers, o.BackwardRows() * kKeys}, o.real);
    raw = torch::empty({workers, o.BackwardRows() * kKeys}, o.real);
    block_max = torch::empty({workers, kRows}, o.real);
    correction = torch::empty({workers, kRows}, o.real);
    if (o.Bf16()) tile16 = torch::empty({workers, tile}, o.q.options());
    if (o.Bf16() && !HasOneDnnBf16Gemm()) {
      // The widest product: a one-tile forward's [R, Lk] scores, or a block's [C, d].
      const int64_t widest = std::max(tile, kKeys * std::max({o.dh, o.dv, o.BackwardRows()}));
      product16 = torch::empty({workers, widest}, o.q.options());
    }
  }
  static torch::Tensor Slot(const torch::Tensor& t, int worker, int64_t rows, int64_t cols) {
    return t[worker].narrow(0, 0, rows * cols).view({rows, cols});
  }
  // The product scratch of `worker` (undefined for float operands, or with oneDNN's GEMM).
  torch::Tensor Scratch(int worker) const {
    return product16.defined() ? product16[worker] : product16;
  }
  // x as a product's operand: itself, or its bf16 copy in this worker's tile.
  torch::Tensor Operand(const torch::Tensor& x, int worker) const {
    if (!tile16.defined()) return x;
    return Slot(tile16, worker, x.size(0), x.size(1)).copy_(x);
  }
  // This worker's bf16 tile [rows, cols] for the passes to write a product's operand into;
  // undefined where the operands are float.
  torch::Tensor Bf16Slot(int worker, int64_t rows, int64_t cols) const {
    return tile16.defined() ? Slot(tile16, worker, rows, cols) : tile16;
  }
  // t's first entry as the passes take bf16 (uint16_t), or null for an undefined t.
  static uint16_t* Bits(const torch::Tensor& t) {
    return t.defined() ? reinterpret_cast<uint16_t*>(t.data_ptr<at::BFloat16>()) : nullptr;
  }
};

// The tensors a forward leaves: ctx [B, Lq, H dv]; the row maximum and the reciprocal of
// the row sum of exp(score - max), [B, H, Lq].
struct RowStatistics {
  torch::Tensor ctx, max, inv_sum;
};

// Rows [r0, r0 + R) of head h of element b in one tile of all keys: the scores, their
// two-pass softmax (statistics straight into out), the product with V scaled by 1 / sum.
void ForwardOneTile(const Operands& o, int64_t b, int64_t h, int64_t r0, int64_t R, int worker,
                    Tiles& t, RowStatistics& out) {
  auto acc = out.ctx[b].narrow(0, r0, R).narrow(1, h * o.dv, o.dv);
  auto inv_sum = out.inv_sum[b][h].narrow(0, r0, R);
  auto s = Tiles::Slot(t.s, worker, R, o.Lk);
  const auto scratch = t.Scratch(worker);
  Product(s, o.q[b][h].narrow(0, r0, R), o.k[b][h].t(), o.scale, false, scratch);
  // bf16 operands: the weights go straight into the product's bf16 operand.
  const auto weights16 = t.Bf16Slot(worker, R, o.Lk);
  TileSoftmax(o.Tile(b, r0, R, 0, o.Lk, s), s.data_ptr<float>(), o.Lk,
              out.max[b][h].narrow(0, r0, R).data_ptr<float>(), inv_sum.data_ptr<float>(),
              Tiles::Bits(weights16), o.Lk);
  Product(acc, weights16.defined() ? weights16 : s, o.v[b][h], 1, false, scratch);
  acc.mul_(inv_sum.unsqueeze(1));
}

// Rows [r0, r0 + R) of head h of element b: the running maximum and sum over key blocks,
// the context rescaled as the maximum grows.
void ForwardRows(const Operands& o, int64_t b, int64_t h, int64_t r0, int64_t R, int worker,
                 Tiles& t, RowStatistics& out) {
  if (o.OneTileForward()) {
    ForwardOneTile(o, b, h, r0, R, worker, t, out);
    return;
  }
  auto acc = out.ctx[b].narrow(0, r0, R).narrow(1, h * o.dv, o.dv);
  auto m = out.max[b][h].narrow(0, r0, R).unsqueeze(1);
  auto l = out.inv_sum[b][h].narrow(0, r0, R).unsqueeze(1);
  auto bm = t.block_max[worker].narrow(0, 0, R).unsqueeze(1);
  auto corr = t.correction[worker].narrow(0, 0, R).unsqueeze(1);
  torch::Tensor no_raw;
  for (int64_t c0 = 0; c0 < o.Lk; c0 += kKeys) {
    const int64_t C = std::min(kKeys, o.Lk - c0);
    auto s = Tiles::Slot(t.s, worker, R, C);
    o.Scores(b, h, r0, R, c0, C, s, no_raw, t.Scratch(worker));
    const auto vc = o.v[b][h].narrow(0, c0, C);
    if (c0 == 0) {
      at::amax_out(m, s, {1}, true);
      s.sub_(m).exp_();
      at::sum_out(l, s, 1, true);
      Product(acc, t.Operand(s, worker), vc, 1, false, t.Scratch(worker));
      continue;
    }
    at::amax_out(bm, s, {1}, true);
    at::maximum_out(bm, bm, m);
    at::sub_out(corr, m, bm).exp_();
    m.copy_(bm);
    s.sub_(m).exp_();
    l.mul_(corr).add_(s.sum(1, true));
    acc.mul_(corr);
    Product(acc, t.Operand(s, worker), vc, 1, true, t.Scratch(worker));
  }
  l.reciprocal_();
  acc.mul_(l);
}

// The gradients one head of one element writes: dq, dk, dv [B, L, H d] and, when defined,
// dprior [B, Lq, Lk] (zeros the heads add to: callers give each task all heads of an element).
struct Gradients {
  torch::Tensor dq, dk, dv, dprior;
};

// d = rowsum(dctx * ctx) [B, H, Lq], the softmax backward's per-row term; dctx in the
// operands' dtype (bf16 for bf16 operands).
void BackwardHead(const Operands& o, const RowStatistics& saved, const torch::Tensor& dctx,
                  const torch::Tensor& d, int64_t b, int64_t h, int worker, Tiles& t,
                  Gradients& g) {
  const auto q = o.q[b][h], k = o.k[b][h], v = o.v[b][h];
  const auto dout = dctx[b].narrow(1, h * o.dv, o.dv);
  auto dq = g.dq[b].narrow(1, h * o.dh, o.dh), dk = g.dk[b].narrow(1, h * o.dh, o.dh),
       dv = g.dv[b].narrow(1, h * o.dv, o.dv);
  for (int64_t r0 = 0; r0 < o.Lq; r0 += o.BackwardRows()) {
    const int64_t R = std::min(o.BackwardRows(), o.Lq - r0);
    const auto qr = q.narrow(0, r0, R), dor = dout.narrow(0, r0, R);
    const auto m = saved.max[b][h].narrow(0, r0, R).unsqueeze(1);
    const auto inv_l = saved.inv_sum[b][h].narrow(0, r0, R).unsqueeze(1);
    const auto dr = d[b][h].narrow(0, r0, R).unsqueeze(1);
    auto dqr = dq.narrow(0, r0, R);
    for (int64_t c0 = 0; c0 < o.Lk; c0 += kKeys) {
      const int64_t C = std::min(kKeys, o.Lk - c0);
      auto p = Tiles::Slot(t.s, worker, R, C), ds = Tiles::Slot(t.ds, worker, R, C);
      const auto scratch = t.Scratch(worker);
      const auto vc = v.narrow(0, c0, C), kc = k.narrow(0, c0, C);
      torch::Tensor ds_operand;  // dS as the products' operand
      if (o.TwoPass()) {
        // p from the statistics, then dS in one pass over dP (dprior beside it).
        auto raw = Tiles::Slot(t.raw, worker, R, C);
        Product(raw, qr, kc.t(), o.scale, false, scratch);
        const ScoreTile tile = o.Tile(b, r0, R, c0, C, raw);
        // bf16 operands: the passes write p's and then dS's bf16 operand into one tile (dV's
        // product has read p's by the time dS's is written).
        const auto operand16 = t.Bf16Slot(worker, R, C);
        TileWeights(tile, m.data_ptr<float>(), inv_l.data_ptr<float>(), p.data_ptr<float>(), C,
                    Tiles::Bits(operand16), C);
        Product(dv.narrow(0, c0, C), (operand16.defined() ? operand16 : p).t(), dor, 1, r0 > 0,
                scratch);
        Product(ds, dor, vc.t(), 1, false, scratch);
        float* dprior = g.dprior.defined()
                            ? g.dprior[b].narrow(0, r0, R).narrow(1, c0, C).data_ptr<float>()
                            : nullptr;
        TileScoreGradients(tile, p.data_ptr<float>(), C, dr.data_ptr<float>(), ds.data_ptr<float>(),
                           C, dprior, o.Lk, Tiles::Bits(operand16), C);
        ds_operand = operand16.defined() ? operand16 : ds;
      } else {
        auto raw = g.dprior.defined() ? Tiles::Slot(t.raw, worker, R, C) : torch::Tensor();
        o.Scores(b, h, r0, R, c0, C, p, raw, scratch);
        p.sub_(m).exp_().mul_(inv_l);
        Product(dv.narrow(0, c0, C), t.Operand(p, worker).t(), dor, 1, r0 > 0, scratch);
        Product(ds, dor, vc.t(), 1, false, scratch);
        ds.sub_(dr).mul_(p);  // the gradient of the masked scores
        if (o.keep.defined()) ds.mul_(o.keep[b].narrow(0, c0, C));
        if (g.dprior.defined()) {
          g.dprior[b].narrow(0, r0, R).narrow(1, c0, C).addcmul_(ds, raw);
        }
        if (o.prior.defined()) ds.mul_(o.prior[b].narrow(0, r0, R).narrow(1, c0, C));
        ds_operand = t.Operand(ds, worker);
      }
      Product(dqr, ds_operand, kc, o.scale, c0 > 0, scratch);
      Product(dk.narrow(0, c0, C), ds_operand.t(), qr, o.scale, r0 > 0, scratch);
    }
  }
}

class FusedAttentionFunction : public torch::autograd::Function<FusedAttentionFunction> {
 public:
  // q, k, v in any floating dtype; `gemm`: the products' operand dtype (bf16 under CPU bf16
  // autocast). The gradients come back in the scores' dtype, never rounded to bf16.
  static torch::Tensor forward(AutogradContext* ctx, const torch::Tensor& q_in,
                               const torch::Tensor& k_in, const torch::Tensor& v_in,
                               const torch::Tensor& prior, const torch::Tensor& key_mask,
                               double scale, bool fill, torch::ScalarType gemm,
                               std::shared_ptr<WorkerPool> workers) {
    const auto q = ProductOperand(q_in, gemm), k = ProductOperand(k_in, gemm),
               v = ProductOperand(v_in, gemm);
    const Operands o(q, k, v, prior, key_mask, scale, fill ? KeyMask::kFill : KeyMask::kAdd);
    RowStatistics out;
    out.ctx = torch::empty({o.B, o.Lq, o.H * o.dv}, o.real);
    out.max = torch::empty({o.B, o.H, o.Lq}, o.real);
    out.inv_sum = torch::empty({o.B, o.H, o.Lq}, o.real);
    TaskRunner runner(std::move(workers));
    Tiles tiles(runner.workers(), o);
    const int64_t blocks = (o.Lq + kRows - 1) / kRows;
    runner.Run(o.B * o.H * blocks, [&](int64_t task, int worker) {
      const int64_t bh = task / blocks, r0 = task % blocks * kRows;
      ForwardRows(o, bh / o.H, bh % o.H, r0, std::min(kRows, o.Lq - r0), worker, tiles, out);
    });
    ctx->save_for_backward(
        {q, k, v, Placeholder(o.prior, q), key_mask, out.ctx, out.max, out.inv_sum});
    ctx->saved_data["scale"] = scale;
    ctx->saved_data["fill"] = fill;
    ctx->saved_data["prior_grad"] = Given(prior) && prior.requires_grad();
    ctx->saved_data["workers"] = SavePool(runner.pool());
    return out.ctx;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    const auto s = ctx->get_saved_variables();
    const bool fill = ctx->saved_data["fill"].toBool();
    const Operands o(s[0], s[1], s[2], s[3], s[4], ctx->saved_data["scale"].toDouble(),
                     fill ? KeyMask::kFill : KeyMask::kAdd);
    const RowStatistics saved{s[5], s[6], s[7]};
    const auto dctx = grads[0].to(o.real.dtype()).contiguous();
    const auto d =
        (dctx * saved.ctx).view({o.B, o.Lq, o.H, o.dv}).sum(-1).transpose(1, 2).contiguous();
    const auto dctx_operand = o.Bf16() ? dctx.to(torch::kBFloat16) : dctx;
    Gradients g;
    // The first row block writes dk and dv, the first key block dq (no zeros to add to),
    // unless there are no tiles at all.
    const auto gradient = [&](int64_t length, int64_t width) {
      return o.Lq > 0 && o.Lk > 0 ? torch::empty({o.B, length, o.H * width}, o.real)
                                  : torch::zeros({o.B, length, o.H * width}, o.real);
    };
    g.dq = gradient(o.Lq, o.dh);
    g.dk = gradient(o.Lk, o.dh);
    g.dv = gradient(o.Lk, o.dv);
    const bool prior_grad = ctx->saved_data["prior_grad"].toBool();
    if (prior_grad) g.dprior = torch::zeros({o.B, o.Lq, o.Lk}, o.real);
    TaskRunner runner(SavedPool(ctx->saved_data["workers"]));
    Tiles tiles(runner.workers(), o);
    // Tasks own disjoint slices of the gradients: (element, head), or whole elements when
    // the heads sum into one dprior.
    const int64_t per_task = prior_grad ? o.H : 1;
    runner.Run(o.B * o.H / per_task, [&](int64_t task, int worker) {
      for (int64_t i = 0; i < per_task; ++i) {
        const int64_t bh = task * per_task + i;
        BackwardHead(o, saved, dctx_operand, d, bh / o.H, bh % o.H, worker, tiles, g);
      }
    });
    // Autograd casts each gradient to its input's dtype where they differ.
    const auto heads = [&](const torch::Tensor& t, int64_t width) {
      return t.view({o.B, t.size(1), o.H, width}).transpose(1, 2);
    };
    return {heads(g.dq, o.dh), heads(g.dk, o.dh), heads(g.dv, o.dv),
            g.dprior,          torch::Tensor(),   torch::Tensor(),
            torch::Tensor(),   torch::Tensor(),   torch::Tensor()};
  }
};

void CheckProblem(const AttentionProblem& p) {
  SRPOSE_CHECK(p.q.dim() == 4 && p.k.dim() == 4 && p.v.dim() == 4,
               "attention: q, k and v must be [B, H, L, d]");
  const int64_t B = p.q.size(0), H = p.q.size(1), Lq = p.q.size(2), Lk = p.k.size(2);
  SRPOSE_CHECK(p.k.size(0) == B && p.v.size(0) == B && p.k.size(1) == H && p.v.size(1) == H &&
                   p.v.size(2) == Lk && p.k.size(3) == p.q.size(3),
               "attention: q ", p.q.sizes(), ", k ", p.k.sizes(), " and v ", p.v.sizes(),
               " do not agree");
  SRPOSE_CHECK(!p.prior.defined() || p.prior.sizes() == torch::IntArrayRef({B, Lq, Lk}),
               "attention: the prior must be [B, Lq, Lk] = [", B, ", ", Lq, ", ", Lk, "], got ",
               p.prior.sizes());
  SRPOSE_CHECK(!p.key_mask.defined() || (p.key_mask.scalar_type() == torch::kBool &&
                                         p.key_mask.sizes() == torch::IntArrayRef({B, Lk})),
               "attention: the key mask must be bool [B, Lk] = [", B, ", ", Lk, "]");
}

}  // namespace

bool UseFusedAttention(const torch::Tensor& q) {
  if (!q.device().is_cpu()) return false;
  const auto dtype = q.scalar_type();
  if (AutocastEnabled(at::kCPU)) {
    return AutocastDtype(at::kCPU) == torch::kBFloat16 &&
           (dtype == torch::kFloat32 || dtype == torch::kBFloat16);
  }
  return dtype == torch::kFloat32 || dtype == torch::kFloat64;
}

AttentionPath ParseAttentionPath(const std::string& name) {
  if (name == "auto") return AttentionPath::kAuto;
  if (name == "fused") return AttentionPath::kFused;
  SRPOSE_CHECK(name == "plain", "attention: expected auto, fused or plain, got '", name, "'");
  return AttentionPath::kPlain;
}

bool TakesFusedAttention(AttentionPath path, const torch::Tensor& q, int64_t keys) {
  if (path == AttentionPath::kPlain || !UseFusedAttention(q)) return false;
  const bool float_softmax =
      q.scalar_type() == torch::kFloat32 || q.scalar_type() == torch::kBFloat16;
  return path == AttentionPath::kFused || (float_softmax && SoftmaxRowsRunAvx512()) ||
         q.size(0) * q.size(1) * q.size(2) * keys >= kFusedAttentionMinScores;
}

torch::Tensor FusedAttention(const AttentionProblem& p) {
  CheckProblem(p);
  SRPOSE_CHECK(UseFusedAttention(p.q),
               "fused attention: needs float32 or float64 CPU operands outside autocast, or "
               "float32 / bf16 ones under CPU bf16 autocast, got ",
               p.q.scalar_type(), " on ", p.q.device());
  // Under bf16 autocast the products take bf16 operands, as autocast's matmul would cast
  // them; the prior, the softmax and the context stay float32.
  const auto dtype = AutocastEnabled(at::kCPU) ? torch::kBFloat16 : p.q.scalar_type();
  const auto real = dtype == torch::kBFloat16 ? torch::kFloat32 : dtype;
  const auto ctx = FusedAttentionFunction::apply(
      p.q, p.k, p.v, p.prior.defined() ? p.prior.to(real) : Placeholder(p.prior, p.q),
      Placeholder(p.key_mask, p.q), p.scale, p.mask_mode == KeyMask::kFill, dtype, p.workers);
  return ctx.view({p.q.size(0), p.q.size(2), p.q.size(1), p.v.size(3)}).transpose(1, 2);
}

}  // namespace srpose
