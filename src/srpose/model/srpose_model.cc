#include "srpose/model/srpose_model.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <tuple>
#include <utility>
#include <vector>

#include "srpose/core/error.h"
#include "srpose/core/onednn.h"
#include "srpose/core/precision.h"
#include "srpose/core/runtime.h"
#include "srpose/core/torch_compat.h"
#include "srpose/geometry/rotation.h"
#include "srpose/model/feed_forward.h"
#include "srpose/model/fused_attention.h"
#include "srpose/model/fused_inference.h"
#include "srpose/model/linear.h"
#include "srpose/model/recompute.h"

namespace srpose {
namespace {

namespace nn = torch::nn;

// LayerNorm of float32 input: under bf16 autocast the Linear before it yields bf16, which
// LibTorch 1.13's CPU layer_norm refuses beside float32 weights (its statistics want
// float32 anyway); float32 and float64 input pass unchanged.
struct Float32LayerNormImpl : nn::LayerNormImpl {
  using nn::LayerNormImpl::LayerNormImpl;
  torch::Tensor forward(const torch::Tensor& x) {
    return nn::LayerNormImpl::forward(AtLeastFloat32(x));
  }
};
TORCH_MODULE(Float32LayerNorm);

nn::Sequential MakeFfn(int d) {
  // Names .0 .1 .3 match the released keys (GELU at .2 has no parameters).
  return nn::Sequential(nn::Linear(2 * d, 2 * d),
                        Float32LayerNorm(nn::LayerNormOptions({2 * d}).eps(1e-5)), nn::GELU(),
                        nn::Linear(2 * d, d));
}

nn::Sequential MakeHead(int d, int out) {
  return nn::Sequential(nn::Linear(2 * d, d), nn::ReLU(), nn::Linear(d, d / 2), nn::ReLU(),
                        nn::Linear(d / 2, out));
}

// [B, M, H*dh] -> [B, H, M, dh]
torch::Tensor SplitHeads(const torch::Tensor& x, int heads) {
  return x.view({x.size(0), x.size(1), heads, -1}).transpose(1, 2);
}

// [B, H, M, dh] -> [B, M, H*dh]
torch::Tensor MergeHeads(const torch::Tensor& x) {
  return x.transpose(1, 2).reshape({x.size(0), x.size(2), -1});
}

torch::Tensor MaskedMean(const torch::Tensor& tokens, const torch::Tensor& mask) {
  const auto x = AtLeastFloat32(tokens);
  if (!mask.defined()) return x.mean(1);
  const auto m = mask.unsqueeze(-1).to(x.dtype());
  return (x * m).sum(1) / m.sum(1).clamp_min(1.0);
}

void CheckTensor(const torch::Tensor& t, const char* name, int64_t rank) {
  SRPOSE_CHECK(t.defined(), "model input '", name, "' is missing");
  SRPOSE_CHECK(t.dim() == rank, "model input '", name, "' must have ", rank, " dimensions, got ",
               t.sizes());
  SRPOSE_CHECK(t.is_floating_point() || t.scalar_type() == torch::kBool, "model input '", name,
               "' must be floating point, got ", t.scalar_type());
  if (t.is_floating_point()) {
    SRPOSE_CHECK(torch::isfinite(t).all().item<bool>(), "model input '", name,
                 "' contains NaN or infinite values");
  }
}

constexpr bool kUseSdpa = SRPOSE_HAS_SDPA;

// The attention kernel's pool from the model's workers, if the block has them.
std::shared_ptr<WorkerPool> KernelWorkers(LazyWorkerPool* workers) {
  return workers ? workers->Get(std::max(1, Threads())) : nullptr;
}

}  // namespace

void CheckPoseInput(const PoseInput& in, int descriptor_dim, bool object_task,
                    bool need_image_size) {
  CheckTensor(in.keypoints0, "keypoints0", 3);
  CheckTensor(in.keypoints1, "keypoints1", 3);
  CheckTensor(in.descriptors0, "descriptors0", 3);
  CheckTensor(in.descriptors1, "descriptors1", 3);
  CheckTensor(in.intrinsics0, "intrinsics0", 3);
  CheckTensor(in.intrinsics1, "intrinsics1", 3);
  const int64_t B = in.keypoints0.size(0);
  const int64_t M = in.keypoints0.size(1), N = in.keypoints1.size(1);
  SRPOSE_CHECK(M > 0 && N > 0, "model input has no keypoints (view 0: ", M, ", view 1: ", N, ")");
  SRPOSE_CHECK(in.keypoints0.size(2) == 2 && in.keypoints1.size(2) == 2,
               "keypoints must be [B, M, 2] (x, y), got ", in.keypoints0.sizes(), " and ",
               in.keypoints1.sizes());
  SRPOSE_CHECK(in.descriptors0.sizes() == torch::IntArrayRef({B, M, descriptor_dim}),
               "descriptors0 must be [", B, ", ", M, ", ", descriptor_dim, "] for this model, got ",
               in.descriptors0.sizes());
  SRPOSE_CHECK(in.descriptors1.sizes() == torch::IntArrayRef({B, N, descriptor_dim}),
               "descriptors1 must be [", B, ", ", N, ", ", descriptor_dim, "] for this model, got ",
               in.descriptors1.sizes());
  SRPOSE_CHECK(in.keypoints1.size(0) == B, "keypoints1 batch ", in.keypoints1.size(0),
               " != keypoints0 batch ", B);
  for (const auto* K : {&in.intrinsics0, &in.intrinsics1}) {
    SRPOSE_CHECK(K->sizes() == torch::IntArrayRef({B, 3, 3}), "intrinsics must be [", B,
                 ", 3, 3], got ", K->sizes());
    const auto det = torch::det(K->to(torch::kFloat64));
    SRPOSE_CHECK((det.abs() > 1e-12).all().item<bool>(),
                 "intrinsics matrix is singular (det = ", det.abs().min().item<double>(), ")");
  }
  if (in.mask0.defined()) {
    SRPOSE_CHECK(in.mask0.sizes() == torch::IntArrayRef({B, M}), "mask0 must be [B, M]");
  }
  if (in.mask1.defined()) {
    SRPOSE_CHECK(in.mask1.sizes() == torch::IntArrayRef({B, N}), "mask1 must be [B, N]");
  }
  if (need_image_size) {
    for (const auto* s : {&in.image_size0, &in.image_size1}) {
      SRPOSE_CHECK(s->defined() && s->sizes() == torch::IntArrayRef({B, 2}),
                   "image_size0/1 [B, 2] are required when model.intrinsic_calibration is off");
      SRPOSE_CHECK((*s > 0).all().item<bool>(), "image sizes must be positive");
    }
  }
  if (object_task) {
    SRPOSE_CHECK(in.bbox0.defined() && in.bbox0.sizes() == torch::IntArrayRef({B, 4}),
                 "the object task needs bbox0 [B, 4] = (x0, y0, x1, y1)");
    SRPOSE_CHECK(torch::isfinite(in.bbox0).all().item<bool>(), "bbox0 contains NaN or inf");
    const auto b = in.bbox0;
    SRPOSE_CHECK((b.select(1, 2) >= b.select(1, 0)).all().item<bool>() &&
                     (b.select(1, 3) >= b.select(1, 1)).all().item<bool>(),
                 "bbox0 is inverted (need x0 <= x1 and y0 <= y1), got ", b);
  }
}

SelfBlockImpl::SelfBlockImpl(int d_model, int num_heads)
    : num_heads_(num_heads), head_dim_(d_model / num_heads) {
  Wqkv = register_module("Wqkv", nn::Linear(d_model, 3 * d_model));
  out_proj = register_module("out_proj", nn::Linear(d_model, d_model));
  ffn = register_module("ffn", MakeFfn(d_model));
}

torch::Tensor SelfAttention(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v,
                            const torch::Tensor& key_mask, bool sdpa) {
  const double scale = 1.0 / std::sqrt(double(q.size(-1)));
  // Additive rather than boolean: a view whose keys are all masked then attends uniformly
  // (as the explicit path does) instead of producing NaN.
  torch::Tensor bias;
  if (key_mask.defined())
    bias = torch::zeros(key_mask.sizes(), q.options()).masked_fill_(~key_mask, kMaskedLogit);
#if SRPOSE_HAS_SDPA
  if (sdpa) {
    // An undefined tensor inside the optional is refused: no mask is nullopt.
    const auto mask = bias.defined() ? std::optional<at::Tensor>(bias) : std::nullopt;
    return at::scaled_dot_product_attention(q, k, v, mask, 0.0, false, scale);
  }
#else
  SRPOSE_CHECK(!sdpa, "scaled_dot_product_attention needs LibTorch >= 2.1");
#endif
  auto scores = AtLeastFloat32(torch::matmul(q, k.transpose(-2, -1))).mul_(scale);
  if (bias.defined()) scores.add_(bias);
  return torch::matmul(torch::softmax(scores, -1), v);
}

SelfBlockImpl::Heads SelfBlockImpl::Project(const torch::Tensor& x,
                                            const torch::Tensor& encoding) const {
  const int64_t B = x.size(0), M = x.size(1), H = num_heads_, dh = head_dim_;
  // Wqkv's rows are interleaved per head (the released layout): row h * 3dh + j * 3 + c,
  // c = q, k, v. Gathered into q | k | v order (a 3d x d copy, not one of the activations),
  // the product comes out as three blocks whose last stride is 1.
  const auto order = torch::arange(3 * H * dh, torch::dtype(torch::kLong).device(x.device()))
                         .view({H, dh, 3})
                         .permute({2, 0, 1})
                         .reshape(-1);
  auto qkv = Linear(x, Wqkv->weight.index_select(0, order), Wqkv->bias.index_select(0, order))
                 .view({B, M, 3, H, dh});
  if (encoding.defined()) {
    // q + e and k + e, e shared by every head, in one add over the three blocks.
    qkv = qkv + torch::stack({encoding, encoding, torch::zeros_like(encoding)}, 2).unsqueeze(3);
  }
  // unbind's backward stacks the three gradients in one go (three selects would each zero
  // a [B, M, 3, H, dh] gradient and then add them up).
  const auto parts = qkv.unbind(2);
  return {parts[0].transpose(1, 2), parts[1].transpose(1, 2), parts[2].transpose(1, 2)};
}

torch::Tensor SelfBlockImpl::forward(const torch::Tensor& x, const torch::Tensor& encoding,
                                     const torch::Tensor& key_mask) {
  const int64_t B = x.size(0), M = x.size(1);
  const Heads h = Project(x, encoding);
  torch::Tensor context;
  if (!kUseSdpa && TakesFusedAttention(attention_, h.q, M)) {
    const double scale = 1.0 / std::sqrt(double(head_dim_));
    const auto workers = KernelWorkers(workers_.get());
    context = FusedAttention({h.q, h.k, h.v, {}, key_mask, scale, KeyMask::kAdd, workers});
  } else {
    const auto mask = key_mask.defined() ? key_mask.view({B, 1, 1, M}) : key_mask;
    context = SelfAttention(h.q, h.k, h.v, mask, kUseSdpa);
  }
  const auto message = Linear(*out_proj, MergeHeads(context));
  return x + FeedForward(ffn, x, message, KernelWorkers(workers_.get()));
}

CrossBlockImpl::CrossBlockImpl(int d_model, int num_heads, double init_logit)
    : num_heads_(num_heads), head_dim_(d_model / num_heads) {
  to_qk = register_module("to_qk", nn::Linear(d_model, d_model));
  if (init_logit > 0) {
    // A constant bias b adds |b|^2 / sqrt(dh) to every score; multiplied by S it favours
    // the descriptor matches (S near 1) over the rest (S near 1/2) from the first step.
    torch::NoGradGuard no_grad;
    to_qk->bias.fill_(std::sqrt(init_logit / std::sqrt(double(head_dim_))));
  }
  to_v = register_module("to_v", nn::Linear(d_model, d_model));
  to_out = register_module("to_out", nn::Linear(d_model, d_model));
  ffn = register_module("ffn", MakeFfn(d_model));
}

namespace {

// The cross block's two contexts with the stock ops: softmax over [B, H, M, N] scores, in
// float32 under bf16 autocast (the prior multiplies them), rows for view 0, columns for 1.
std::pair<torch::Tensor, torch::Tensor> PlainCrossContexts(
    const torch::Tensor& a0, const torch::Tensor& a1, const torch::Tensor& b0,
    const torch::Tensor& b1, const torch::Tensor& prior, const torch::Tensor& mask0,
    const torch::Tensor& mask1, torch::Tensor* attention01) {
  auto sim = AtLeastFloat32(torch::matmul(a0, a1.transpose(-2, -1)));
  if (prior.defined()) sim.mul_(prior.unsqueeze(1));  // guidance multiplies, never adds
  const int64_t B = a0.size(0), M = a0.size(2), N = a1.size(2);
  const auto sim01 =
      mask1.defined() ? sim.masked_fill(~mask1.view({B, 1, 1, N}), kMaskedLogit) : sim;
  const auto sim10 =
      mask0.defined() ? sim.masked_fill(~mask0.view({B, 1, M, 1}), kMaskedLogit) : sim;
  const auto attn01 = torch::softmax(sim01, -1);
  const auto attn10 = torch::softmax(sim10, -2);
  if (attention01) *attention01 = attn01.mean(1);
  return {torch::matmul(attn01, b1), torch::matmul(attn10.transpose(-2, -1), b0)};
}

}  // namespace

bool CrossBlockImpl::TakesKernel(const torch::Tensor& x0, int64_t keys) const {
  // The kernel's choice reads the queries' shape [B, H, M, *], dtype and device only.
  const auto heads = x0.unsqueeze(1).expand({x0.size(0), num_heads_, x0.size(1), x0.size(2)});
  return TakesFusedAttention(attention_, heads, keys);
}

std::pair<torch::Tensor, torch::Tensor> CrossBlockImpl::forward(
    const torch::Tensor& x0, const torch::Tensor& x1, const torch::Tensor& prior,
    const torch::Tensor& mask0, const torch::Tensor& mask1, torch::Tensor* attention01,
    const torch::Tensor& prior_t) {
  const double scale = std::pow(double(head_dim_), -0.25);
  const auto a0 = SplitHeads(Linear(*to_qk, x0), num_heads_),
             a1 = SplitHeads(Linear(*to_qk, x1), num_heads_);
  const auto b0 = SplitHeads(Linear(*to_v, x0), num_heads_),
             b1 = SplitHeads(Linear(*to_v, x1), num_heads_);
  torch::Tensor c0, c1;  // view 0's context over view 1's values, and the reverse
  const auto workers = KernelWorkers(workers_.get());
  if (!attention01 && TakesKernel(x0, x1.size(1))) {
    // The column softmax (attn10) is the row softmax of the transposed problem.
    const auto prior10 = prior_t.defined() || !prior.defined() ? prior_t : prior.transpose(1, 2);
    c0 = FusedAttention({a0, a1, b1, prior, mask1, scale * scale, KeyMask::kFill, workers});
    c1 = FusedAttention({a1, a0, b0, prior10, mask0, scale * scale, KeyMask::kFill, workers});
  } else {
    std::tie(c0, c1) =
        PlainCrossContexts(a0 * scale, a1 * scale, b0, b1, prior, mask0, mask1, attention01);
  }
  return {x0 + FeedForward(ffn, x0, Linear(*to_out, MergeHeads(c0)), workers),
          x1 + FeedForward(ffn, x1, Linear(*to_out, MergeHeads(c1)), workers)};
}

// One layer: a self block, then a guided cross block (or a second self block when the
// cross-attention ablation is on), registered as `self_attn` and `cross_attn`.
struct SRPoseImpl::Layer : torch::nn::Module {
  Layer(const ModelOptions& o) {
    self_attn = register_module("self_attn", SelfBlock(o.d_model, o.num_heads));
    if (o.cross_attention) {
      cross_attn =
          register_module("cross_attn", CrossBlock(o.d_model, o.num_heads, o.cross_init_logit));
    } else {
      second_self = register_module("cross_attn", SelfBlock(o.d_model, o.num_heads));
    }
  }

  // The plain formulation: x = {x0, x1} in, updated tokens out.
  std::pair<torch::Tensor, torch::Tensor> forward(
      const torch::Tensor& x0, const torch::Tensor& x1, const torch::Tensor& e0,
      const torch::Tensor& e1, const torch::Tensor& prior, const torch::Tensor& mask0,
      const torch::Tensor& mask1, torch::Tensor* attention01, const torch::Tensor& prior_t) {
    auto y0 = self_attn(x0, e0, mask0);
    auto y1 = self_attn(x1, e1, mask1);
    if (cross_attn) return cross_attn->forward(y0, y1, prior, mask0, mask1, attention01, prior_t);
    return {second_self(y0, e0, mask0), second_self(y1, e1, mask1)};
  }

  SelfBlock self_attn{nullptr}, second_self{nullptr};
  CrossBlock cross_attn{nullptr};
};

namespace {

// The object prompt: view 0 keeps the keypoints inside its box, first and in their order
// (padded per batch element and masked), and index0 maps them back to the input.
void PromptWithBox(const torch::Tensor& bbox0, torch::Tensor* kpts0, torch::Tensor* desc0,
                   torch::Tensor* prior, torch::Tensor* mask0, torch::Tensor* index0) {
  const int64_t B = kpts0->size(0);
  // Which keypoints the box holds, at their given positions (keypoint 0 too, before the
  // zeroing below, as released).
  const auto x = kpts0->select(2, 0), y = kpts0->select(2, 1);
  const auto box = bbox0.to(kpts0->dtype());
  auto inside = (x >= box.select(1, 0).unsqueeze(1)) & (x <= box.select(1, 2).unsqueeze(1)) &
                (y >= box.select(1, 1).unsqueeze(1)) & (y <= box.select(1, 3).unsqueeze(1));
  // Released quirk: keypoint 0 of view 0 is zeroed (descriptor, position, row of S) and
  // doubles as the padding entry.
  *kpts0 = kpts0->clone();
  *desc0 = desc0->clone();
  *prior = prior->clone();
  kpts0->select(1, 0).zero_();
  desc0->select(1, 0).zero_();
  prior->select(1, 0).zero_();
  if (mask0->defined()) inside = inside & *mask0;
  const auto counts = inside.sum(1);
  const int64_t kept = std::max<int64_t>(1, counts.max().item<int64_t>());
  // A stable sort puts the kept keypoints first, in their original order.
  const auto order = std::get<1>(torch::sort((~inside).to(torch::kInt), true, 1, false));
  const auto valid = torch::arange(kept, counts.options()).unsqueeze(0) < counts.unsqueeze(1);
  const auto index =
      torch::where(valid, order.narrow(1, 0, kept), torch::zeros_like(valid, torch::kLong));
  *kpts0 = kpts0->gather(1, index.unsqueeze(-1).expand({B, kept, 2}));
  *desc0 = desc0->gather(1, index.unsqueeze(-1).expand({B, kept, desc0->size(2)}));
  *prior = prior->gather(1, index.unsqueeze(-1).expand({B, kept, prior->size(2)}));
  *mask0 = valid;
  *index0 = index;
}

}  // namespace

SRPoseImpl::SRPoseImpl(const ModelOptions& options, int descriptor_dim)
    : options_(options), descriptor_dim_(descriptor_dim) {
  options_.Check();
  SRPOSE_CHECK(descriptor_dim > 0, "model: descriptor width must be positive, got ",
               descriptor_dim);
  options_.descriptor_dim = descriptor_dim;
  const int d = options_.d_model;
  posenc = register_module("posenc", nn::Linear(2, options_.head_dim()));
  if (options_.token_position) token_posenc = register_module("token_posenc", nn::Linear(2, d));
  if (descriptor_dim != d)
    input_proj = register_module("input_proj", nn::Linear(descriptor_dim, d));
  transformers = register_module("transformers", nn::ModuleList());
  for (int l = 0; l < options_.n_layers; ++l)
    transformers->push_back(std::make_shared<Layer>(options_));
  ForEachBlock([&](auto& block) { block.set_workers(pool_); });
  rotation_regressor = register_module("rotation_regressor", MakeHead(d, 6));
  translation_regressor = register_module("translation_regressor", MakeHead(d, 3));
}

torch::Tensor SRPoseImpl::Calibrate(const torch::Tensor& keypoints, const torch::Tensor& K,
                                    const torch::Tensor& image_size) const {
  if (!options_.intrinsic_calibration) {
    return keypoints * (2.0 / image_size.unsqueeze(1).to(keypoints.dtype())) - 1.0;
  }
  // p = (K^-1 [x, y, 1])[0:2]; K's last row is (0, 0, 1), so no division.
  const auto Kinv = torch::inverse(K);
  const auto A = Kinv.narrow(1, 0, 2).narrow(2, 0, 2);
  const auto c = Kinv.narrow(1, 0, 2).select(2, 2);
  return torch::matmul(keypoints, A.transpose(1, 2)) + c.unsqueeze(1);
}

void SRPoseImpl::RunLayers(torch::Tensor& x0, torch::Tensor& x1, const torch::Tensor& e0,
                           const torch::Tensor& e1, const torch::Tensor& prior,
                           const torch::Tensor& mask0, const torch::Tensor& mask1,
                           bool want_attention, PoseOutput* out) {
  const bool recompute = recompute_layers_ && torch::GradMode::is_enabled();
  // The cross blocks' kernel reads the prior transposed: one contiguous copy for all layers.
  torch::Tensor prior_t;
  const auto& first = transformers->ptr<Layer>(0)->cross_attn;
  if (prior.defined() && first && first->TakesKernel(x0, x1.size(1))) {
    prior_t = prior.transpose(1, 2).contiguous();
  }
  for (size_t l = 0; l < transformers->size(); ++l) {
    const auto layer = transformers->ptr<Layer>(l);
    const bool attention = want_attention && l + 1 == transformers->size();
    if (recompute && !attention) {
      using torch::autograd::variable_list;
      // The node holds the layer, so the graph stays valid if the caller drops the model.
      const variable_list y = RunRecomputed(
          [layer](const variable_list& v) {
            const auto [y0, y1] =
                layer->forward(v[0], v[1], v[2], v[3], v[4], v[5], v[6], nullptr, v[7]);
            return variable_list{y0, y1};
          },
          {x0, x1, e0, e1, prior, mask0, mask1, prior_t});
      x0 = y[0];
      x1 = y[1];
    } else {
      std::tie(x0, x1) = layer->forward(x0, x1, e0, e1, prior, mask0, mask1,
                                        attention ? &out->cross_attention01 : nullptr, prior_t);
    }
  }
}

template <typename Fn>
void SRPoseImpl::ForEachBlock(const Fn& fn) {
  for (size_t l = 0; l < transformers->size(); ++l) {
    auto& layer = *transformers->ptr<Layer>(l);
    fn(*layer.self_attn);
    if (layer.cross_attn) fn(*layer.cross_attn);
    if (layer.second_self) fn(*layer.second_self);
  }
}

void SRPoseImpl::set_attention(AttentionPath path) {
  ForEachBlock([&](auto& block) { block.set_attention(path); });
}

std::vector<FusedLayer> SRPoseImpl::FusedLayers() {
  std::vector<FusedLayer> layers;
  for (size_t l = 0; l < transformers->size(); ++l) {
    auto& layer = *transformers->ptr<Layer>(l);
    layers.push_back({layer.self_attn.get(), layer.cross_attn ? layer.cross_attn.get() : nullptr,
                      layer.second_self ? layer.second_self.get() : nullptr});
  }
  return layers;
}

std::shared_ptr<WorkerPool> SRPoseImpl::FusedPool() { return pool_->Get(std::max(1, Threads())); }

namespace {

// S = (cos + 1) / 2 of every descriptor pair, [B, M, N]. Clamped norms: batch padding and
// the object prompt's zeroed keypoint have zero descriptors, which must give S = 1/2
// (masked anyway), not NaN. Always float32 (bf16 would quantise cosines near 1, where
// matches are told apart).
torch::Tensor DescriptorPrior(const torch::Tensor& desc0, const torch::Tensor& desc1) {
  const ScopedAutocast fp32(AutocastState{});
  const auto n0 = desc0 / desc0.norm(2, -1, true).clamp_min(1e-12);
  const auto n1 = desc1 / desc1.norm(2, -1, true).clamp_min(1e-12);
  const bool constant =
      !torch::GradMode::is_enabled() || (!n0.requires_grad() && !n1.requires_grad());
  const auto cpu_float = [](const torch::Tensor& t) {
    return t.device().is_cpu() && t.scalar_type() == torch::kFloat32 && t.numel() > 0;
  };
  if (constant && cpu_float(n0) && cpu_float(n1) && HasOneDnnSgemm()) {
    // Without a gradient to keep: S = 0.5 n0 n1^T + 0.5 straight from oneDNN's GEMM, one
    // pass over [B, M, N] instead of a product and two more.
    auto s = torch::full({n0.size(0), n0.size(1), n1.size(1)}, 0.5, n0.options());
    for (int64_t b = 0; b < n0.size(0); ++b) {
      auto element = s[b];
      SRPOSE_CHECK(OneDnnGemmInto(element, n0[b], n1[b].t(), 0.5, true),
                   "descriptor prior: oneDNN's GEMM refused ", n0[b].sizes(), " x ", n1[b].sizes());
    }
    return s;
  }
  return (torch::matmul(n0, n1.transpose(1, 2)) + 1.0) / 2.0;
}

}  // namespace

PoseOutput SRPoseImpl::forward(const PoseInput& in, bool want_attention) {
  if (!in.checked) {
    CheckPoseInput(in, descriptor_dim_, options_.object_task(), !options_.intrinsic_calibration);
  }
  auto kpts0 = in.keypoints0, desc0 = in.descriptors0;
  const auto& kpts1 = in.keypoints1;
  const auto& desc1 = in.descriptors1;
  torch::Tensor mask0 = in.mask0, mask1 = in.mask1;
  const int64_t B = kpts0.size(0), M = kpts0.size(1);

  torch::Tensor prior;  // S = (cos + 1) / 2 from the raw descriptors
  if (options_.guidance || options_.object_task()) prior = DescriptorPrior(desc0, desc1);

  PoseOutput out;
  out.index0 = torch::arange(M, torch::TensorOptions().dtype(torch::kLong).device(kpts0.device()))
                   .unsqueeze(0)
                   .expand({B, M});
  if (options_.object_task()) PromptWithBox(in.bbox0, &kpts0, &desc0, &prior, &mask0, &out.index0);
  if (!options_.guidance) prior = torch::Tensor();
  // Which view-0 tokens attention sees: the valid ones, or (released_box_padding) the box
  // prompt's padding copies too; the pooling always takes the valid ones only.
  torch::Tensor attend0 = mask0;
  if (options_.object_task() && options_.released_box_padding) {
    attend0 = in.mask0.defined() ? in.mask0.gather(1, out.index0) : torch::Tensor();
  }

  const auto p0 = Calibrate(kpts0, in.intrinsics0, in.image_size0);
  const auto p1 = Calibrate(kpts1, in.intrinsics1, in.image_size1);
  torch::Tensor e0, e1;
  if (options_.position_encoding) {
    e0 = Linear(*posenc, p0);
    e1 = Linear(*posenc, p1);
  }
  auto x0 = input_proj ? Linear(*input_proj, desc0) : desc0;
  auto x1 = input_proj ? Linear(*input_proj, desc1) : desc1;
  if (token_posenc) {
    x0 = x0 + token_posenc(p0);
    x1 = x1 + token_posenc(p1);
  }
  if (UseFusedPath(x0) && UseFusedPath(x1) && (!e0.defined() || UseFusedPath(e0))) {
    FusedTokens tokens{x0, x1, e0, e1, prior, attend0, mask1};
    RunFusedLayers(FusedLayers(), options_.d_model, &tokens,
                   want_attention ? &out.cross_attention01 : nullptr, FusedPool().get());
    x0 = tokens.x0;
    x1 = tokens.x1;
  } else {
    RunLayers(x0, x1, e0, e1, prior, attend0, mask1, want_attention, &out);
  }
  const auto pooled = torch::cat({MaskedMean(x0, mask0), MaskedMean(x1, mask1)}, -1);
  const ScopedAutocast fp32(AutocastState{});  // the pose head is small: float32 always
  out.rotation = geometry::Rotation6dToMatrix(rotation_regressor->forward(pooled));
  out.translation = translation_regressor->forward(pooled);
  out.valid0 = mask0.defined()
                   ? mask0
                   : torch::ones({B, kpts0.size(1)},
                                 torch::TensorOptions().dtype(torch::kBool).device(kpts0.device()));
  return out;
}

PoseOutput ForwardAt(SRPoseImpl& model, const PoseInput& input, Precision precision,
                     bool want_attention) {
  // The input's device is the model's (forward refuses others); undefined input is
  // forward's to refuse.
  const torch::Device device =
      input.keypoints0.defined() ? input.keypoints0.device() : torch::Device(torch::kCPU);
  const ScopedMatmulPrecision matmul(precision, device);
  const ScopedAutocast autocast(AutocastState::For(precision, device.type()));
  return model.forward(input, want_attention);
}

}  // namespace srpose
