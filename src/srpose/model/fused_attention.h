// One attention kernel for training on the CPU, forward and backward, in the
// flash-attention scheme: score tiles of [rows, keys] stay in a worker's cache, the
// softmax runs over key blocks with a running maximum and sum, and no [B, H, Lq, Lk]
// tensor is written or kept for backward; backward recomputes each tile from the saved row
// statistics (docs/PERFORMANCE.md, "Fused attention for training").
#pragma once

#include <torch/types.h>

#include <cstdint>
#include <memory>
#include <string>

#include "srpose/core/worker_pool.h"

namespace srpose {

// How a masked key leaves a score: kAdd adds kMaskedLogit (the self blocks; the gradient
// still reaches the score), kFill replaces it (the cross block's masked_fill).
enum class KeyMask { kAdd, kFill };

// out = softmax(mask(scale q k^T * prior)) v for every batch element and head.
struct AttentionProblem {
  torch::Tensor q;         // [B, H, Lq, dh], last stride 1
  torch::Tensor k;         // [B, H, Lk, dh], last stride 1
  torch::Tensor v;         // [B, H, Lk, dv], last stride 1
  torch::Tensor prior;     // optional [B, Lq, Lk]: multiplies every head's scores
  torch::Tensor key_mask;  // optional [B, Lk] bool, true: attend
  double scale = 1.0;      // on q k^T, before the prior
  KeyMask mask_mode = KeyMask::kAdd;
  // Optional: the serial-ops pool of Threads() workers that forward and backward run on
  // (the model's). Without it each call makes its own, which costs thread starts and
  // LibTorch's per-thread setup (it remakes the process's pthreadpool) every time.
  std::shared_ptr<WorkerPool> workers;
};

// True for operands the kernel takes: CPU, float32 or float64 with CPU autocast off, or
// float32 / bf16 under CPU bf16 autocast (then its products take bf16 operands).
bool UseFusedAttention(const torch::Tensor& q);

// Which path the blocks' attention takes (trainer.attention).
enum class AttentionPath {
  kAuto,   // the kernel where it applies and the plain path's scores would be large
  kFused,  // the kernel wherever it applies
  kPlain,  // the stock ops, keeping [B, H, Lq, Lk] scores and softmax for backward
};
AttentionPath ParseAttentionPath(const std::string& name);  // "auto", "fused", "plain"

// kAuto's bound where the kernel's softmax is not AVX-512 (AVX2 passes, float64): from 2^25
// score entries (128 MiB in float32; batch 8 of the paper's 1024 keypoints, 4 heads) the
// plain path keeps half a GiB per block for backward, and the kernel's memory saving
// outweighs its cost: with dh 16-64 its tiles' products run below the batched products'
// rate, and backward recomputes the scores. With the AVX-512 softmax passes the kernel is
// the faster path from 128 keypoints up, and kAuto takes it at every size
// (docs/PERFORMANCE.md, "The allocator, and auto attention").
constexpr int64_t kFusedAttentionMinScores = int64_t{1} << 25;

// Whether attention of q [B, H, Lq, dh] over `keys` keys takes the kernel on `path`.
bool TakesFusedAttention(AttentionPath path, const torch::Tensor& q, int64_t keys);

// The context [B, H, Lq, dv] (a view of [B, Lq, H dv] storage, so merging the heads is
// free), differentiable in q, k, v and the prior. Runs on Threads() workers; refuses
// operands UseFusedAttention rejects. Elsewhere the blocks keep their [B, H, Lq, Lk] path.
torch::Tensor FusedAttention(const AttentionProblem& problem);

}  // namespace srpose
