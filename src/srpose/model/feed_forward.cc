#include "srpose/model/feed_forward.h"

#include <torch/csrc/autograd/custom_function.h>
#include <torch/torch.h>

#include <algorithm>
#include <optional>

#include "srpose/model/linear.h"
#include "srpose/model/norm_gelu.h"
#include "srpose/model/task_runner.h"

namespace srpose {
namespace {

using torch::autograd::AutogradContext;
using torch::autograd::variable_list;

// Rows per row-pass task: 64 rows of 2d = 512 float32 are 128 KiB, in a core's L2.
constexpr int64_t kPassRows = 64;

// a b^T + bias, [rows, out] float32.
torch::Tensor Affine(const torch::Tensor& a, const torch::Tensor& weight,
                     const torch::Tensor& bias) {
  auto y = torch::empty({a.size(0), weight.size(0)}, bias.options());
  y.copy_(bias.expand({a.size(0), weight.size(0)}));
  DenseProduct(y, a, weight.t(), true);
  return y;
}

uint16_t* Bits(const torch::Tensor& t) {
  return reinterpret_cast<uint16_t*>(t.data_ptr<at::BFloat16>());
}

// The LayerNorm's input rows [r0, r0 + n) and its affine.
NormGeluRows RowsOf(const torch::Tensor& h, int64_t r0, int64_t n, const torch::Tensor& gamma,
                    const torch::Tensor& beta) {
  NormGeluRows rows;
  rows.h = h.data_ptr<float>() + r0 * h.size(1);
  rows.ld_h = h.size(1);
  rows.rows = n;
  rows.width = h.size(1);
  rows.gamma = gamma.data_ptr<float>();
  rows.beta = beta.data_ptr<float>();
  return rows;
}

int64_t Tasks(int64_t rows) { return (rows + kPassRows - 1) / kPassRows; }

// y = gelu(LN(xm W0^T + b0)) W3^T + b3 for xm = [x, message] (rows [T, d] each), the
// products' operands in `gemm` (float32, or bf16 under CPU bf16 autocast) and float32
// accumulation. Backward keeps xm and the GELU's output in `gemm`, the LayerNorm's float32
// input and its row statistics.
class FusedFeedForward : public torch::autograd::Function<FusedFeedForward> {
 public:
  static torch::Tensor forward(AutogradContext* ctx, const torch::Tensor& x,
                               const torch::Tensor& message, const torch::Tensor& w0,
                               const torch::Tensor& b0, const torch::Tensor& gamma,
                               const torch::Tensor& beta, const torch::Tensor& w3,
                               const torch::Tensor& b3, double eps, torch::ScalarType gemm,
                               std::shared_ptr<WorkerPool> workers) {
    const int64_t T = x.size(0), d = x.size(1), width = w0.size(0);
    auto xm = torch::empty({T, 2 * d}, x.options().dtype(gemm));
    xm.narrow(1, 0, d).copy_(x);
    xm.narrow(1, d, d).copy_(message);
    const auto w0g = w0.to(gemm).contiguous(), w3g = w3.to(gemm).contiguous();
    const auto h = Affine(xm, w0g, b0);
    auto g = torch::empty({T, width}, xm.options());
    auto mean = torch::empty({T}, h.options()), rstd = torch::empty({T}, h.options());
    const bool bf16 = gemm == torch::kBFloat16;
    TaskRunner runner(std::move(workers));
    runner.Run(Tasks(T), [&](int64_t task, int) {
      const int64_t r0 = task * kPassRows, n = std::min(kPassRows, T - r0);
      NormGeluForward(RowsOf(h, r0, n, gamma, beta), static_cast<float>(eps),
                      bf16 ? nullptr : g.data_ptr<float>() + r0 * width, width,
                      bf16 ? Bits(g) + r0 * width : nullptr, width, mean.data_ptr<float>() + r0,
                      rstd.data_ptr<float>() + r0);
    });
    ctx->save_for_backward({xm, h, g, mean, rstd, w0g, w3g, gamma, beta});
    ctx->saved_data["workers"] = SavePool(runner.pool());
    return Affine(g, w3g, b3);
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    const auto s = ctx->get_saved_variables();
    const auto &xm = s[0], &h = s[1], &g = s[2], &mean = s[3], &rstd = s[4], &w0g = s[5],
               &w3g = s[6], &gamma = s[7], &beta = s[8];
    const int64_t T = h.size(0), width = h.size(1), d = xm.size(1) / 2;
    const bool bf16 = xm.scalar_type() == torch::kBFloat16;
    const auto f32 = h.options();
    const auto dy = grads[0].to(torch::kFloat32).contiguous();
    const auto dy_operand = dy.to(xm.scalar_type());
    // Each product writes every entry of its output (beta 0).
    auto dw3 = torch::empty(w3g.sizes(), f32), dg = torch::empty({T, width}, f32);
    DenseProduct(dw3, dy_operand.t(), g, false);
    DenseProduct(dg, dy_operand, w3g, false);
    // dh in the first product's operand dtype; per task, the columns' sums (gamma, beta,
    // b0), added up in task order so that the result does not depend on the scheduling.
    auto dh = torch::empty({T, width}, xm.options());
    auto sums = torch::zeros({Tasks(T), 3, width}, f32);
    TaskRunner runner(SavedPool(ctx->saved_data["workers"]));
    auto scratch = torch::empty({runner.workers(), width}, f32);
    runner.Run(Tasks(T), [&](int64_t task, int worker) {
      const int64_t r0 = task * kPassRows, n = std::min(kPassRows, T - r0);
      float* sum = sums[task].data_ptr<float>();
      float* dh32 = bf16 ? scratch[worker].data_ptr<float>() : dh.data_ptr<float>() + r0 * width;
      NormGeluBackward(RowsOf(h, r0, n, gamma, beta), mean.data_ptr<float>() + r0,
                       rstd.data_ptr<float>() + r0, dg.data_ptr<float>() + r0 * width, width, dh32,
                       bf16 ? 0 : width, bf16 ? Bits(dh) + r0 * width : nullptr, width, sum,
                       sum + width, sum + 2 * width);
    });
    const auto column_sums = sums.sum(0);
    auto dw0 = torch::empty(w0g.sizes(), f32), dxm = torch::empty({T, 2 * d}, f32);
    DenseProduct(dw0, dh.t(), xm, false);
    DenseProduct(dxm, dh, w0g, false);
    return {dxm.narrow(1, 0, d),
            dxm.narrow(1, d, d),
            dw0,
            column_sums[2],
            column_sums[0],
            column_sums[1],
            dw3,
            dy.sum(0),
            torch::Tensor(),
            torch::Tensor(),
            torch::Tensor()};
  }
};

struct Modules {
  const torch::nn::LinearImpl& l0;
  const torch::nn::LayerNormImpl& norm;
  const torch::nn::LinearImpl& l3;
};

Modules Of(const torch::nn::Sequential& ffn) {
  return {*ffn->ptr<torch::nn::LinearImpl>(0), *ffn->ptr(1)->as<torch::nn::LayerNormImpl>(),
          *ffn->ptr<torch::nn::LinearImpl>(3)};
}

// The products' operand dtype where the one function applies.
std::optional<torch::ScalarType> FusedOperands(const torch::nn::Sequential& ffn,
                                               const torch::Tensor& x,
                                               const torch::Tensor& message) {
  const Modules m = Of(ffn);
  const auto f32 = [](const torch::Tensor& t) {
    return t.defined() && t.scalar_type() == torch::kFloat32 && t.device().is_cpu();
  };
  if (!HasNormGeluRows() || !f32(x) || !f32(message) || x.sizes() != message.sizes() ||
      x.numel() == 0 || !f32(m.l0.bias) || !f32(m.l3.bias) || !f32(m.norm.weight) ||
      !f32(m.norm.bias) || m.norm.options.normalized_shape().size() != 1 ||
      m.l0.weight.size(1) != 2 * x.size(-1) || m.l3.weight.size(1) != m.l0.weight.size(0) ||
      m.norm.weight.size(0) != m.l0.weight.size(0)) {
    return std::nullopt;
  }
  if (ffn->ptr(2)->as<torch::nn::GELUImpl>()->options.approximate() != "none") return std::nullopt;
  // What oneDNN takes for x against each weight (their [*, d] views: the shapes are checked
  // above).
  const int64_t d = x.size(-1);
  const auto first = OneDnnLinearOperands(x, m.l0.weight.narrow(1, 0, d));
  if (!first || first != OneDnnLinearOperands(x, m.l3.weight.narrow(1, 0, d))) return std::nullopt;
  return first;
}

}  // namespace

bool FusesFeedForward(torch::nn::Sequential ffn, const torch::Tensor& x,
                      const torch::Tensor& message) {
  return FusedOperands(ffn, x, message).has_value();
}

torch::Tensor FeedForward(torch::nn::Sequential ffn, const torch::Tensor& x,
                          const torch::Tensor& message,
                          const std::shared_ptr<WorkerPool>& workers) {
  const auto gemm = FusedOperands(ffn, x, message);
  const Modules m = Of(ffn);
  if (!gemm) {
    const auto layers = ffn->begin();
    auto h = Linear(m.l0, torch::cat({x, message}, -1));
    h = layers[1].forward(h);  // LayerNorm (float32 under autocast: srpose_model.cc)
    h = layers[2].forward(h);  // GELU
    return Linear(m.l3, h);
  }
  const auto rows = [](const torch::Tensor& t) { return t.reshape({-1, t.size(-1)}); };
  const auto y = FusedFeedForward::apply(rows(x), rows(message), m.l0.weight, m.l0.bias,
                                         m.norm.weight, m.norm.bias, m.l3.weight, m.l3.bias,
                                         m.norm.options.eps(), *gemm, workers);
  auto sizes = x.sizes().vec();
  sizes.back() = m.l3.weight.size(0);
  return y.view(sizes);
}

}  // namespace srpose
