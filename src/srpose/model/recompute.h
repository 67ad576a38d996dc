// Activation checkpointing (trainer.recompute_layers): a segment of the network runs
// without keeping its activations, and its outputs get one autograd node that, when
// backward reaches it, reruns the segment with autograd on and back-propagates through the
// rerun (PyTorch's reentrant torch.utils.checkpoint). Activations then cost one segment's
// worth instead of every segment's, for one more forward of compute. Gradients reach the
// parameters' .grad from inside the outer backward, so the outer call must be
// Tensor::backward / autograd::backward, not autograd::grad restricted to some inputs.
#pragma once

#include <torch/csrc/autograd/variable.h>

#include <functional>

namespace srpose {

using SegmentFn =
    std::function<torch::autograd::variable_list(const torch::autograd::variable_list&)>;

// Runs fn(inputs) with autograd on but without keeping fn's activations; a second backward
// through the same node is refused with a message.
torch::autograd::variable_list RunRecomputed(const SegmentFn& fn,
                                             const torch::autograd::variable_list& inputs);

}  // namespace srpose
