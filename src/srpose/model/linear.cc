#include "srpose/model/linear.h"

#include <torch/csrc/autograd/custom_function.h>
#include <torch/torch.h>

#include <optional>

#include "srpose/core/error.h"
#include "srpose/core/onednn.h"
#include "srpose/core/torch_compat.h"

namespace srpose {

// float32 outside autocast (dnnl_sgemm), bf16 under CPU bf16 autocast
// (dnnl_gemm_bf16bf16f32, float32 accumulation into float32 outputs).
std::optional<torch::ScalarType> OneDnnLinearOperands(const torch::Tensor& x,
                                                      const torch::Tensor& weight) {
  if (!x.device().is_cpu() || !weight.device().is_cpu() ||
      weight.scalar_type() != torch::kFloat32 || x.dim() < 1 || weight.dim() != 2 ||
      x.size(-1) != weight.size(1)) {
    return std::nullopt;
  }
  if (!AutocastEnabled(at::kCPU)) {
    if (x.scalar_type() == torch::kFloat32 && HasOneDnnSgemm()) return torch::kFloat32;
    return std::nullopt;
  }
  const bool bf16_input = x.scalar_type() == torch::kFloat32 || x.scalar_type() == torch::kBFloat16;
  if (AutocastDtype(at::kCPU) == torch::kBFloat16 && bf16_input && HasOneDnnBf16Gemm()) {
    return torch::kBFloat16;
  }
  return std::nullopt;
}

namespace {

using torch::autograd::AutogradContext;
using torch::autograd::variable_list;

// y = x W^T + b with the products' operands in `gemm` (float32, or bf16 copies of x and W,
// which backward keeps: half the memory of float32 ones); y, dW and db are float32, dx x's
// dtype.
class OneDnnLinear : public torch::autograd::Function<OneDnnLinear> {
 public:
  static torch::Tensor forward(AutogradContext* ctx, const torch::Tensor& x,
                               const torch::Tensor& weight, const torch::Tensor& bias,
                               torch::ScalarType gemm) {
    const int64_t in = weight.size(1), out = weight.size(0);
    const auto rows = x.reshape({-1, in}).to(gemm).contiguous();
    const auto w = weight.to(gemm).contiguous();
    auto y = torch::empty({rows.size(0), out}, weight.options());
    const bool has_bias = bias.numel() > 0;
    if (has_bias) y.copy_(bias.expand({rows.size(0), out}));
    if (rows.size(0) > 0 && in > 0 && out > 0) {
      DenseProduct(y, rows, w.t(), has_bias);
    } else if (!has_bias) {
      y.zero_();
    }
    ctx->save_for_backward({rows, w});
    ctx->saved_data["bias"] = has_bias;
    ctx->saved_data["x_dtype"] = static_cast<int64_t>(x.scalar_type());
    auto sizes = x.sizes().vec();
    sizes.back() = out;
    return y.view(sizes);
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    const auto saved = ctx->get_saved_variables();
    const auto& rows = saved[0];
    const auto& w = saved[1];
    const auto dy = grads[0].reshape({-1, w.size(0)});
    const auto dy_operand = dy.to(w.scalar_type()).contiguous();
    torch::Tensor dx, dw, db;
    const bool empty = dy.size(0) == 0 || w.numel() == 0;
    // A product writes every entry of its output without reading it (beta 0): only a product
    // with nothing to sum needs zeros.
    const auto output = [&](torch::IntArrayRef sizes) {
      const auto options = dy.options().dtype(torch::kFloat32);
      return empty ? torch::zeros(sizes, options) : torch::empty(sizes, options);
    };
    if (ctx->needs_input_grad(0)) {
      dx = output({dy.size(0), w.size(1)});
      if (!empty) DenseProduct(dx, dy_operand, w, false);
      auto sizes = grads[0].sizes().vec();
      sizes.back() = w.size(1);
      const auto x_dtype = static_cast<torch::ScalarType>(ctx->saved_data["x_dtype"].toInt());
      dx = dx.view(sizes).to(x_dtype);
    }
    if (ctx->needs_input_grad(1)) {
      dw = output(w.sizes());
      if (!empty) DenseProduct(dw, dy_operand.t(), rows, false);
    }
    if (ctx->saved_data["bias"].toBool() && ctx->needs_input_grad(2)) {
      db = dy.sum(0, false, torch::kFloat32);
    }
    return {dx, dw, db, torch::Tensor()};
  }
};

}  // namespace

void DenseProduct(torch::Tensor out, const torch::Tensor& a, const torch::Tensor& b,
                  bool accumulate) {
  SRPOSE_CHECK(OneDnnGemmInto(out, a, b, 1.0, accumulate), "Linear: oneDNN's GEMM refused ",
               a.sizes(), " x ", b.sizes());
}

torch::Tensor Linear(const torch::Tensor& x, const torch::Tensor& weight,
                     const torch::Tensor& bias) {
  // Shapes that do not fit go to LibTorch's linear too, which refuses them by name.
  const bool bias_fits = !bias.defined() || (bias.dim() == 1 && bias.size(0) == weight.size(0) &&
                                             bias.scalar_type() == torch::kFloat32);
  const auto gemm = OneDnnLinearOperands(x, weight);
  if (!gemm || !bias_fits) return torch::nn::functional::linear(x, weight, bias);
  // LibTorch 1.13's custom functions take no undefined tensor: no bias travels as an empty one.
  return OneDnnLinear::apply(x, weight, bias.defined() ? bias : torch::empty({0}, weight.options()),
                             *gemm);
}

torch::Tensor Linear(const torch::nn::LinearImpl& layer, const torch::Tensor& x) {
  return Linear(x, layer.weight, layer.bias);
}

}  // namespace srpose
