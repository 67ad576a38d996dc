// Gradient clipping without a host sync: LibTorch's clip_grad_norm_ returns the norm as a
// host double, so every clipped step would wait for the device; this one keeps the norm and
// the scale on the device.
#pragma once

#include <torch/types.h>

#include <vector>

namespace srpose {

// Scales the parameters' gradients so that their global 2-norm is at most `max_norm`
// (scale max_norm / (norm + 1e-6), capped at 1, as torch.nn.utils.clip_grad_norm_);
// parameters without a gradient are skipped.
void ClipGradNorm(const std::vector<torch::Tensor>& parameters, double max_norm);

}  // namespace srpose
