// The fused CPU inference of the SRPose layers: CPU inputs with gradients off (float32, or
// under bf16 autocast with bf16 products) run here instead of the blocks' plain forward
// (same math, docs/PERFORMANCE.md; in float32 equal to the plain path to ~1e-6,
// tests/model/fused_forward_test.cc).
#pragma once

#include <torch/types.h>

#include <vector>

#include "srpose/core/worker_pool.h"
#include "srpose/model/srpose_model.h"

namespace srpose {

// Logit for masked keys: finite, so a row with no valid key stays finite (uniform). The
// plain blocks use it too.
constexpr double kMaskedLogit = -1e30;

// One layer's blocks: a self block, then a cross block or (ablation) a second self block.
struct FusedLayer {
  SelfBlockImpl* self_attn = nullptr;
  CrossBlockImpl* cross_attn = nullptr;
  SelfBlockImpl* second_self = nullptr;
};

// The tokens x0 [B, M, d] / x1 [B, N, d] and what the layers read: position encodings
// [B, *, dh], the prior S [B, M, N] and the masks (each may be undefined).
struct FusedTokens {
  torch::Tensor x0, x1, e0, e1, prior, mask0, mask1;
};

// True for tensors the fused path takes (CPU, gradients off; float32, or float32 / bf16
// under CPU bf16 autocast).
bool UseFusedPath(const torch::Tensor& x);

// Runs the layers on tokens->x0 / x1 (replaced by the outputs) with the pool's workers;
// attention01, when given, receives the last cross block's head-averaged attention.
void RunFusedLayers(const std::vector<FusedLayer>& layers, int d_model, FusedTokens* tokens,
                    torch::Tensor* attention01, WorkerPool* pool);

}  // namespace srpose
