#include "srpose/model/recompute.h"

#include <torch/csrc/autograd/function.h>
#include <torch/csrc/autograd/functions/utils.h>
#include <torch/torch.h>

#include <memory>
#include <utility>
#include <vector>

#include "srpose/core/error.h"
#include "srpose/core/precision.h"

namespace srpose {

using torch::autograd::variable_list;

namespace {

// Backward of a segment run without autograd: reruns it on its saved inputs with autograd
// on, back-propagates the incoming gradients through the rerun (which accumulates the
// parameters' .grad) and returns the inputs' gradients along the segment's edges. The
// rerun happens under the forward's autocast state, so it computes what the forward did.
class RecomputeBackward : public torch::autograd::Node {
 public:
  RecomputeBackward(SegmentFn fn, const variable_list& inputs)
      : fn_(std::move(fn)), autocast_(AutocastState::Current()) {
    for (const auto& t : inputs) {
      needs_grad_.push_back(t.defined() && t.requires_grad());
      inputs_.push_back(t.defined() ? t.detach() : t);
    }
  }

  variable_list apply(variable_list&& grads) override {
    SRPOSE_CHECK(fn_,
                 "a recomputed layer was back-propagated twice (retain_graph is not supported)");
    variable_list inputs;
    for (size_t i = 0; i < inputs_.size(); ++i) {
      inputs.push_back(needs_grad_[i] ? inputs_[i].detach().requires_grad_(true) : inputs_[i]);
    }
    variable_list roots, root_grads;
    {
      torch::AutoGradMode grad_on(true);
      variable_list outputs;
      {
        const ScopedAutocast as_forward(autocast_);
        outputs = fn_(inputs);
      }
      for (size_t k = 0; k < outputs.size(); ++k) {
        if (grads[k].defined() && outputs[k].requires_grad()) {
          roots.push_back(outputs[k]);
          root_grads.push_back(grads[k]);
        }
      }
      if (!roots.empty()) torch::autograd::backward(roots, root_grads);
    }
    variable_list result;
    for (size_t i = 0; i < inputs.size(); ++i) {
      result.push_back(needs_grad_[i] ? inputs[i].grad() : torch::Tensor());
    }
    fn_ = nullptr;  // the segment's inputs and graph are released with the node's work done
    inputs_.clear();
    return result;
  }

 private:
  SegmentFn fn_;
  AutocastState autocast_;
  variable_list inputs_;
  std::vector<bool> needs_grad_;
};

}  // namespace

// Runs fn(inputs) without keeping its activations (called with autograd on); the outputs'
// history is one RecomputeBackward node (attached even when no input needs a gradient,
// since the segment's own parameters do).
variable_list RunRecomputed(const SegmentFn& fn, const variable_list& inputs) {
  variable_list outputs;
  {
    torch::NoGradGuard no_grad;
    outputs = fn(inputs);
  }
  std::shared_ptr<RecomputeBackward> node(new RecomputeBackward(fn, inputs),
                                          torch::autograd::deleteNode);
  node->set_next_edges(torch::autograd::collect_next_edges(inputs));
  for (auto& out : outputs) torch::autograd::set_history(out, node);
  return outputs;
}

}  // namespace srpose
