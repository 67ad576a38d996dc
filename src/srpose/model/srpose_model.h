// The SRPose regressor (docs/MODEL.md "Forward"): sparse keypoints and descriptors of two views
// in, the relative pose T_0to1 = (R, t) out, X1 = R X0 + t (cam1_from_cam0).
//
// Parameters are registered under the released checkpoint's names (without `module.`):
// posenc, input_proj, token_posenc (extension), transformers.<l>.{self_attn,cross_attn},
// rotation_regressor, translation_regressor.
#pragma once

#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>

#include <memory>
#include <optional>
#include <vector>

#include "srpose/core/precision.h"
#include "srpose/core/worker_pool.h"
#include "srpose/model/fused_attention.h"
#include "srpose/model/options.h"

namespace srpose {

struct FusedLayer;

struct PoseInput {
  torch::Tensor keypoints0;    // [B, M, 2] (x, y) pixels of the ORIGINAL image 0
  torch::Tensor descriptors0;  // [B, M, D_in]
  torch::Tensor keypoints1;    // [B, N, 2]
  torch::Tensor descriptors1;  // [B, N, D_in]
  torch::Tensor intrinsics0;   // [B, 3, 3] K of the original image 0
  torch::Tensor intrinsics1;   // [B, 3, 3]
  torch::Tensor mask0;         // optional [B, M] bool, true = real keypoint (batch padding)
  torch::Tensor mask1;         // optional [B, N]
  torch::Tensor image_size0;   // optional [B, 2] (w, h), needed without intrinsic calibration
  torch::Tensor image_size1;   // optional [B, 2]
  torch::Tensor bbox0;         // object task: [B, 4] (x0, y0, x1, y1) pixels, inclusive
  // CheckPoseInput has passed on these tensors (the trainer checks each batch on the host
  // before its copy to the device); forward then skips the checks, whose .item() calls would
  // each wait for the device.
  bool checked = false;
};

struct PoseOutput {
  torch::Tensor rotation;           // [B, 3, 3] R of T_0to1
  torch::Tensor translation;        // [B, 3] t of T_0to1, training-GT units (metres)
  torch::Tensor valid0;             // [B, M'] bool: view-0 keypoints that took part (object prompt)
  torch::Tensor index0;             // [B, M'] int64: their indices into the input keypoints0
  torch::Tensor cross_attention01;  // [B, M', N], head-averaged last-layer attn (on request)
};

// softmax(q k^T / sqrt(dh)) v over the unmasked keys, for q, k, v [B, H, M, dh] and
// key_mask [B, 1, 1, M] (true: attend) or undefined. sdpa: through
// at::scaled_dot_product_attention (LibTorch >= 2.1, SRPOSE_HAS_SDPA; refused before),
// else the explicit product, its scores and softmax in float32 under bf16 autocast.
torch::Tensor SelfAttention(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v,
                            const torch::Tensor& key_mask, bool sdpa);

// Self block: attention within one view, then x + ffn([x, message]).
class SelfBlockImpl : public torch::nn::Module {
 public:
  SelfBlockImpl(int d_model, int num_heads);
  // x [B, M, d], encoding [B, M, dh] or undefined, key_mask [B, M] or undefined.
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& encoding,
                        const torch::Tensor& key_mask);

  // The attention operands q, k, v [B, H, M, dh] of x (q and k with the encoding added),
  // each with a last stride of 1: the fused attention kernels (flash, memory-efficient,
  // cuDNN) take nothing else, and fall back to the [B, H, M, M] math path otherwise.
  struct Heads {
    torch::Tensor q, k, v;
  };
  Heads Project(const torch::Tensor& x, const torch::Tensor& encoding) const;
  // Which attention path (model/fused_attention.h) the block takes.
  void set_attention(AttentionPath path) { attention_ = path; }
  // The serial-ops workers the attention kernel runs on (the model's); null: its own.
  void set_workers(std::shared_ptr<LazyWorkerPool> workers) { workers_ = std::move(workers); }

 private:
  friend struct FusedInference;  // the CPU inference path (fused_inference.cc)
  int num_heads_, head_dim_;
  AttentionPath attention_ = AttentionPath::kAuto;
  std::shared_ptr<LazyWorkerPool> workers_;
  torch::nn::Linear Wqkv{nullptr}, out_proj{nullptr};
  torch::nn::Sequential ffn{nullptr};
};
TORCH_MODULE(SelfBlock);

// Guided cross block: scores a0 a1^T (each scaled by dh^-1/4) times the prior S.
class CrossBlockImpl : public torch::nn::Module {
 public:
  // init_logit > 0: to_qk's bias starts so that every score gains init_logit (see
  // ModelOptions::cross_init_logit); 0 keeps LibTorch's default initialisation.
  CrossBlockImpl(int d_model, int num_heads, double init_logit = 0);
  // prior [B, M, N] or undefined (no guidance); masks [B, M] / [B, N] or undefined.
  // prior_t: the prior transposed and contiguous, which the kernel's view-1 problem reads
  // (a caller with several blocks makes it once); undefined: made here when needed.
  std::pair<torch::Tensor, torch::Tensor> forward(const torch::Tensor& x0, const torch::Tensor& x1,
                                                  const torch::Tensor& prior,
                                                  const torch::Tensor& mask0,
                                                  const torch::Tensor& mask1,
                                                  torch::Tensor* attention01 = nullptr,
                                                  const torch::Tensor& prior_t = {});
  // Whether forward on x0 [B, M, d] against `keys` view-1 tokens takes the attention kernel.
  bool TakesKernel(const torch::Tensor& x0, int64_t keys) const;
  void set_attention(AttentionPath path) { attention_ = path; }
  void set_workers(std::shared_ptr<LazyWorkerPool> workers) { workers_ = std::move(workers); }

 private:
  friend struct FusedInference;
  int num_heads_, head_dim_;
  AttentionPath attention_ = AttentionPath::kAuto;
  std::shared_ptr<LazyWorkerPool> workers_;
  torch::nn::Linear to_qk{nullptr}, to_v{nullptr}, to_out{nullptr};
  torch::nn::Sequential ffn{nullptr};
};
TORCH_MODULE(CrossBlock);

class SRPoseImpl : public torch::nn::Module {
 public:
  SRPoseImpl(const ModelOptions& options, int descriptor_dim);
  // Float32 CPU inputs with gradients off take the fused path (model/fused_inference.h:
  // both views' tokens in one buffer, attention in query tiles on the model's worker pool,
  // docs/PERFORMANCE.md); any other call runs the plain formulation, which autograd and CUDA
  // use.
  PoseOutput forward(const PoseInput& input, bool want_attention = false);
  // Training memory (trainer.recompute_layers): with autograd on, each layer keeps only its
  // inputs for backward and backward reruns it (model/recompute.h, docs/PERFORMANCE.md).
  void set_recompute_layers(bool on) { recompute_layers_ = on; }
  // trainer.attention: float32 / float64 CPU attention outside autocast through the fused
  // kernel (model/fused_attention.h: no [B, H, M, N] tensor kept for backward) or the
  // plain ops; kAuto (the default) takes the kernel where the scores would be large.
  void set_attention(AttentionPath path);
  const ModelOptions& options() const { return options_; }
  int descriptor_dim() const { return descriptor_dim_; }

 private:
  struct Layer;
  torch::Tensor Calibrate(const torch::Tensor& keypoints, const torch::Tensor& K,
                          const torch::Tensor& image_size) const;
  // The plain formulation of the layers (autograd, CUDA, float64).
  void RunLayers(torch::Tensor& x0, torch::Tensor& x1, const torch::Tensor& e0,
                 const torch::Tensor& e1, const torch::Tensor& prior, const torch::Tensor& mask0,
                 const torch::Tensor& mask1, bool want_attention, PoseOutput* out);

  std::vector<FusedLayer> FusedLayers();
  // fn(block) for every self and cross block of every layer.
  template <typename Fn>
  void ForEachBlock(const Fn& fn);
  // The workers of the fused path and the attention kernel (Threads() of them), created on
  // first use.
  std::shared_ptr<WorkerPool> FusedPool();

  ModelOptions options_;
  int descriptor_dim_;
  std::shared_ptr<LazyWorkerPool> pool_ = std::make_shared<LazyWorkerPool>();
  bool recompute_layers_ = false;
  torch::nn::Linear posenc{nullptr}, input_proj{nullptr}, token_posenc{nullptr};
  torch::nn::ModuleList transformers{nullptr};
  torch::nn::Sequential rotation_regressor{nullptr}, translation_regressor{nullptr};
};
TORCH_MODULE(SRPose);

// A forward at `precision` (bf16 autocast, TF32 matmuls on CUDA, or fp32) on the model's
// device; the outputs are float32. Whoever chooses the precision checks it once
// (CheckPrecision), not every forward.
PoseOutput ForwardAt(SRPoseImpl& model, const PoseInput& input, Precision precision,
                     bool want_attention = false);

// Validates shapes, dtypes and finiteness of a PoseInput; throws naming the field.
void CheckPoseInput(const PoseInput& input, int descriptor_dim, bool object_task,
                    bool need_image_size);

}  // namespace srpose
