#include "srpose/model/linear.h"

#include <torch/csrc/autograd/custom_function.h>
#include <torch/torch.h>

#include "srpose/core/error.h"
#include "srpose/core/onednn.h"
#include "srpose/core/torch_compat.h"

namespace srpose {
namespace {

using torch::autograd::AutogradContext;
using torch::autograd::variable_list;

// out = a b (+ out when `accumulate`) through oneDNN's GEMM, which reads transposed views
// as they are (float32, non-empty operands: UsesOneDnnLinear and the callers see to it).
void Product(torch::Tensor out, const torch::Tensor& a, const torch::Tensor& b, bool accumulate) {
  SRPOSE_CHECK(OneDnnGemmInto(out, a, b, 1.0, accumulate), "Linear: oneDNN's GEMM refused ",
               a.sizes(), " x ", b.sizes());
}

class OneDnnLinear : public torch::autograd::Function<OneDnnLinear> {
 public:
  static torch::Tensor forward(AutogradContext* ctx, const torch::Tensor& x,
                               const torch::Tensor& weight, const torch::Tensor& bias) {
    const int64_t in = weight.size(1), out = weight.size(0);
    const auto rows = x.reshape({-1, in}).contiguous();
    const auto w = weight.contiguous();
    auto y = torch::empty({rows.size(0), out}, x.options());
    const bool has_bias = bias.numel() > 0;
    if (has_bias) y.copy_(bias.expand({rows.size(0), out}));
    if (rows.size(0) > 0 && in > 0 && out > 0) {
      Product(y, rows, w.t(), has_bias);
    } else if (!has_bias) {
      y.zero_();
    }
    ctx->save_for_backward({rows, w});
    ctx->saved_data["bias"] = has_bias;
    auto sizes = x.sizes().vec();
    sizes.back() = out;
    return y.view(sizes);
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    const auto saved = ctx->get_saved_variables();
    const auto& rows = saved[0];
    const auto& w = saved[1];
    const auto dy = grads[0].reshape({-1, w.size(0)}).contiguous();
    torch::Tensor dx, dw, db;
    const bool empty = dy.size(0) == 0 || w.numel() == 0;
    if (ctx->needs_input_grad(0)) {
      dx = torch::zeros({dy.size(0), w.size(1)}, dy.options());
      if (!empty) Product(dx, dy, w, false);
      auto sizes = grads[0].sizes().vec();
      sizes.back() = w.size(1);
      dx = dx.view(sizes);
    }
    if (ctx->needs_input_grad(1)) {
      dw = torch::zeros_like(w);
      if (!empty) Product(dw, dy.t(), rows, false);
    }
    if (ctx->saved_data["bias"].toBool() && ctx->needs_input_grad(2)) db = dy.sum(0);
    return {dx, dw, db};
  }
};

}  // namespace

bool UsesOneDnnLinear(const torch::Tensor& x, const torch::Tensor& weight) {
  return HasOneDnnSgemm() && x.device().is_cpu() && weight.device().is_cpu() &&
         x.scalar_type() == torch::kFloat32 && weight.scalar_type() == torch::kFloat32 &&
         !AutocastEnabled(at::kCPU) && x.dim() >= 1 && weight.dim() == 2 &&
         x.size(-1) == weight.size(1);
}

torch::Tensor Linear(const torch::Tensor& x, const torch::Tensor& weight,
                     const torch::Tensor& bias) {
  // Shapes that do not fit go to LibTorch's linear too, which refuses them by name.
  const bool bias_fits = !bias.defined() || (bias.dim() == 1 && bias.size(0) == weight.size(0) &&
                                             bias.scalar_type() == torch::kFloat32);
  if (!UsesOneDnnLinear(x, weight) || !bias_fits) {
    return torch::nn::functional::linear(x, weight, bias);
  }
  // LibTorch 1.13's custom functions take no undefined tensor: no bias travels as an empty one.
  return OneDnnLinear::apply(x, weight, bias.defined() ? bias : torch::empty({0}, x.options()));
}

torch::Tensor Linear(const torch::nn::LinearImpl& layer, const torch::Tensor& x) {
  return Linear(x, layer.weight, layer.bias);
}

torch::Tensor FeedForward(torch::nn::Sequential ffn, const torch::Tensor& x) {
  const auto layers = ffn->begin();
  auto h = Linear(*ffn->ptr<torch::nn::LinearImpl>(0), x);
  h = layers[1].forward(h);  // LayerNorm
  h = layers[2].forward(h);  // GELU
  return Linear(*ffn->ptr<torch::nn::LinearImpl>(3), h);
}

}  // namespace srpose
