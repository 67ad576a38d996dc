// The fused CPU inference path of SRPose::forward against a plain, unoptimised reference of
// docs/MODEL.md's math written here (per batch element, per head, float64), and against the
// autograd path of the same model.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <map>
#include <string>

#include "model/model_testing.h"
#include "srpose/core/precision.h"
#include "srpose/geometry/rotation.h"
#include "srpose/model/srpose_model.h"
#include "testing/testing.h"

namespace srpose {
namespace {

using testing::MaxAbsDiff;
using Params = std::map<std::string, torch::Tensor>;

struct Reference {
  Params p;
  int64_t heads, d;

  torch::Tensor Lin(const torch::Tensor& x, const std::string& name) const {
    return torch::matmul(x, p.at(name + ".weight").t()) + p.at(name + ".bias");
  }
  torch::Tensor Ffn(const torch::Tensor& x, const torch::Tensor& m, const std::string& pre) const {
    auto h = Lin(torch::cat({x, m}, -1), pre + ".ffn.0");
    const auto mu = h.mean(-1, true), var = (h - mu).pow(2).mean(-1, true);
    h = (h - mu) / torch::sqrt(var + 1e-5) * p.at(pre + ".ffn.1.weight") +
        p.at(pre + ".ffn.1.bias");
    h = 0.5 * h * (1 + torch::erf(h / std::sqrt(2.0)));
    return x + Lin(h, pre + ".ffn.3");
  }
  // softmax of s over dim, entries where keep is false excluded.
  static torch::Tensor Softmax(torch::Tensor s, const torch::Tensor& keep, int64_t dim) {
    s = s.masked_fill(~keep, -INFINITY);
    const auto e = (s - std::get<0>(s.max(dim, true))).exp();
    return e / e.sum(dim, true);
  }
  // One view [M, d] (batch element b): interleaved qkv, q += e, k += e.
  torch::Tensor Self(const torch::Tensor& x, const torch::Tensor& e, const torch::Tensor& mask,
                     const std::string& pre) const {
    const int64_t M = x.size(0), dh = d / heads;
    const auto qkv = Lin(x, pre + ".Wqkv");
    auto ctx = torch::zeros({M, d}, x.options());
    for (int64_t h = 0; h < heads; ++h) {
      std::vector<torch::Tensor> c(3);
      for (int64_t ch = 0; ch < 3; ++ch) {
        // feature h * 3dh + j * 3 + ch
        c[ch] = qkv.narrow(1, h * 3 * dh, 3 * dh).view({M, dh, 3}).select(2, ch);
      }
      const auto q = c[0] + e, k = c[1] + e;
      const auto a = Softmax(torch::matmul(q, k.t()) / std::sqrt(double(dh)), mask.view({1, M}), 1);
      ctx.narrow(1, h * dh, dh).copy_(torch::matmul(a, c[2]));
    }
    return Ffn(x, Lin(ctx, pre + ".out_proj"), pre);
  }
  std::pair<torch::Tensor, torch::Tensor> Cross(const torch::Tensor& x0, const torch::Tensor& x1,
                                                const torch::Tensor& S, const torch::Tensor& mask0,
                                                const torch::Tensor& mask1, const std::string& pre,
                                                torch::Tensor* attn01_mean) const {
    const int64_t M = x0.size(0), N = x1.size(0), dh = d / heads;
    const double s = std::pow(double(dh), -0.25);
    const auto a0 = Lin(x0, pre + ".to_qk") * s, a1 = Lin(x1, pre + ".to_qk") * s;
    const auto b0 = Lin(x0, pre + ".to_v"), b1 = Lin(x1, pre + ".to_v");
    auto m0 = torch::zeros({M, d}, x0.options()), m1 = torch::zeros({N, d}, x0.options());
    *attn01_mean = torch::zeros({M, N}, x0.options());
    for (int64_t h = 0; h < heads; ++h) {
      const auto sl = [&](const torch::Tensor& t) { return t.narrow(1, h * dh, dh); };
      const auto sim = torch::matmul(sl(a0), sl(a1).t()) * S;
      const auto attn01 = Softmax(sim, mask1.view({1, N}), 1);
      const auto attn10 = Softmax(sim, mask0.view({M, 1}), 0);
      *attn01_mean += attn01 / double(heads);
      sl(m0).copy_(torch::matmul(attn01, sl(b1)));
      sl(m1).copy_(torch::matmul(attn10.t(), sl(b0)));
    }
    return {Ffn(x0, Lin(m0, pre + ".to_out"), pre), Ffn(x1, Lin(m1, pre + ".to_out"), pre)};
  }
  torch::Tensor Head(const torch::Tensor& f, const std::string& pre) const {
    auto h = torch::relu(Lin(f, pre + ".0"));
    h = torch::relu(Lin(h, pre + ".2"));
    return Lin(h, pre + ".4");
  }

  // Scene task, guidance, calibration and position encoding on.
  PoseOutput Forward(const PoseInput& in, int layers) const {
    const int64_t B = in.keypoints0.size(0);
    std::vector<torch::Tensor> R, t, attn;
    for (int64_t b = 0; b < B; ++b) {
      const auto mask0 =
          in.mask0.defined() ? in.mask0[b] : torch::ones({in.keypoints0.size(1)}, torch::kBool);
      const auto mask1 =
          in.mask1.defined() ? in.mask1[b] : torch::ones({in.keypoints1.size(1)}, torch::kBool);
      const auto d0 = in.descriptors0[b].to(torch::kFloat64),
                 d1 = in.descriptors1[b].to(torch::kFloat64);
      const auto S =
          (torch::matmul(d0 / d0.norm(2, -1, true), (d1 / d1.norm(2, -1, true)).t()) + 1) / 2;
      auto calibrate = [&](const torch::Tensor& kp, const torch::Tensor& K) {
        const auto h =
            torch::cat({kp.to(torch::kFloat64), torch::ones({kp.size(0), 1}, torch::kFloat64)}, 1);
        return torch::matmul(h, torch::inverse(K.to(torch::kFloat64)).t()).narrow(1, 0, 2);
      };
      const auto e0 = Lin(calibrate(in.keypoints0[b], in.intrinsics0[b]), "posenc");
      const auto e1 = Lin(calibrate(in.keypoints1[b], in.intrinsics1[b]), "posenc");
      auto x0 = d0, x1 = d1;
      torch::Tensor a01;
      for (int l = 0; l < layers; ++l) {
        const std::string pre = "transformers." + std::to_string(l);
        x0 = Self(x0, e0, mask0, pre + ".self_attn");
        x1 = Self(x1, e1, mask1, pre + ".self_attn");
        std::tie(x0, x1) = Cross(x0, x1, S, mask0, mask1, pre + ".cross_attn", &a01);
      }
      const auto m0 = mask0.to(torch::kFloat64).unsqueeze(1),
                 m1 = mask1.to(torch::kFloat64).unsqueeze(1);
      const auto f =
          torch::cat({(x0 * m0).sum(0) / m0.sum(), (x1 * m1).sum(0) / m1.sum()}).unsqueeze(0);
      R.push_back(geometry::Rotation6dToMatrix(Head(f, "rotation_regressor")));
      t.push_back(Head(f, "translation_regressor"));
      attn.push_back(a01.unsqueeze(0));
    }
    PoseOutput out;
    out.rotation = torch::cat(R);
    out.translation = torch::cat(t);
    out.cross_attention01 = torch::cat(attn);
    return out;
  }
};

Reference MakeReference(SRPose& model, const ModelOptions& o) {
  Reference r;
  for (const auto& item : model->named_parameters()) {
    r.p[item.key()] = item.value().detach().to(torch::kFloat64);
  }
  r.heads = o.num_heads;
  r.d = o.d_model;
  return r;
}

ModelOptions Options(int d, int heads, int layers) {
  ModelOptions o;
  o.d_model = d;
  o.num_heads = heads;
  o.n_layers = layers;
  return o;
}

// Random weights with a larger spread than the default init, so that attention is peaked.
void Perturb(SRPose& model) {
  torch::NoGradGuard no_grad;
  for (auto& p : model->parameters()) p.add_(torch::randn_like(p) * 0.05);
}

PoseInput MaskedInput(int64_t B, int64_t M, int64_t N, int64_t D) {
  PoseInput in = testing::RandomInput(B, M, N, D);
  in.mask0 = torch::rand({B, M}) > 0.2;
  in.mask1 = torch::rand({B, N}) > 0.3;
  in.mask0.select(1, 0).fill_(true);  // at least one valid key per row
  in.mask1.select(1, 0).fill_(true);
  return in;
}

void ExpectClose(const PoseOutput& out, const PoseOutput& ref, double tol, bool attention) {
  EXPECT_LT(MaxAbsDiff(out.rotation, ref.rotation), tol);
  EXPECT_LT(MaxAbsDiff(out.translation, ref.translation), tol);
  if (attention) {
    EXPECT_LT(MaxAbsDiff(out.cross_attention01, ref.cross_attention01), tol);
  }
}

// Sizes above and around the 128-row attention tiles and 256-row projection blocks.
struct Case {
  int d, heads, layers;
  int64_t B, M, N;
  bool masks;
};

// Names each case in ctest's list by its sizes (gtest would print its bytes, padding included).
void PrintTo(const Case& c, std::ostream* os) {
  *os << "d" << c.d << "_h" << c.heads << "_l" << c.layers << "_B" << c.B << "_M" << c.M << "_N"
      << c.N << (c.masks ? "_masked" : "");
}

// A case's perturbed model in eval mode and its input.
class FusedForward : public ::testing::TestWithParam<Case> {
 protected:
  void SetUp() override {
    const Case& c = GetParam();
    options = Options(c.d, c.heads, c.layers);
    model = SRPose(options, c.d);
    Perturb(model);
    model->eval();
    in = c.masks ? MaskedInput(c.B, c.M, c.N, c.d) : testing::RandomInput(c.B, c.M, c.N, c.d);
  }
  ModelOptions options;
  SRPose model{nullptr};
  PoseInput in;
};

TEST_P(FusedForward, MatchesPlainReferenceAndAutogradPath) {
  const Case c = GetParam();
  const Reference ref = MakeReference(model, options);
  const PoseOutput expected = ref.Forward(in, c.layers);
  for (int threads : {1, 2, 3}) {
    at::set_num_threads(threads);
    torch::NoGradGuard no_grad;  // fused path
    ExpectClose(model->forward(in, true), expected, 1e-5, true);
  }
  const PoseOutput plain = model->forward(in, true);  // gradients on: the autograd path
  ExpectClose(plain, expected, 1e-5, true);
}

INSTANTIATE_TEST_SUITE_P(Sizes, FusedForward,
                         ::testing::Values(Case{32, 4, 2, 2, 50, 40, true},
                                           Case{64, 2, 1, 1, 300, 129, false},
                                           Case{256, 4, 1, 2, 130, 260, true},
                                           Case{256, 4, 2, 1, 257, 7, true}));

// Under CPU bf16 autocast the fused path takes bf16 operands in its products (float32
// residual stream, softmax, LayerNorm): it follows the generic bf16 layers (the autograd
// path under the same autocast) as closely as they follow float32, and its attention rows
// stay distributions.
TEST_P(FusedForward, Bf16ProductsFollowTheGenericBf16Layers) {
  SRPOSE_BF16_OR_SKIP(CheckPrecision(Precision::kBf16, torch::kCPU, "precision"));
  PoseOutput fp32, generic, fused;
  {
    torch::NoGradGuard no_grad;
    fp32 = model->forward(in, true);
  }
  {
    const ScopedAutocast bf16(AutocastState::For(Precision::kBf16, at::kCPU));
    generic = model->forward(in, true);  // gradients on: the generic layers
    torch::NoGradGuard no_grad;
    fused = model->forward(in, true);
  }
  ASSERT_EQ(fused.rotation.scalar_type(), torch::kFloat32);
  EXPECT_FALSE(torch::equal(fused.rotation, fp32.rotation)) << "bf16 did not apply";
  EXPECT_FALSE(torch::equal(fused.rotation, generic.rotation)) << "the fused path did not run";
  const double generic_error = MaxAbsDiff(generic.translation, fp32.translation) +
                               MaxAbsDiff(generic.rotation, fp32.rotation);
  const double fused_error =
      MaxAbsDiff(fused.translation, fp32.translation) + MaxAbsDiff(fused.rotation, fp32.rotation);
  EXPECT_LT(fused_error, 3 * generic_error + 1e-3)
      << "fused " << fused_error << " generic " << generic_error;
  EXPECT_LT(fused_error, 5e-2);
  const auto rows = fused.cross_attention01.sum(-1);
  const auto valid = in.mask0.defined() ? in.mask0 : torch::ones_like(rows, torch::kBool);
  EXPECT_LT((rows - 1).abs().masked_select(valid).max().item<double>(), 1e-4);
}

TEST(FusedForward, SecondSelfBlockAblationAndNoPositionEncodingMatchTheAutogradPath) {
  ModelOptions o = Options(32, 4, 2);
  o.cross_attention = false;
  o.position_encoding = false;
  o.guidance = false;
  SRPose model(o, 16);  // input_proj 16 -> 32
  Perturb(model);
  model->eval();
  const PoseInput in = MaskedInput(2, 140, 90, 16);
  const PoseOutput plain = model->forward(in);
  torch::NoGradGuard no_grad;
  ExpectClose(model->forward(in), plain, 1e-5, false);
}

TEST(FusedForward, ObjectTaskMatchesTheAutogradPath) {
  ModelOptions o = testing::SmallOptions("object");
  SRPose model(o, 32);
  Perturb(model);
  model->eval();
  PoseInput in = testing::RandomInput(2, 150, 60, 32);
  in.bbox0 = torch::tensor({{100.0f, 50.0f, 500.0f, 400.0f}, {0.0f, 0.0f, 320.0f, 240.0f}});
  const PoseOutput plain = model->forward(in);
  torch::NoGradGuard no_grad;
  const PoseOutput fused = model->forward(in);
  ExpectClose(fused, plain, 1e-5, false);
  EXPECT_TRUE(torch::equal(fused.index0, plain.index0));
}

TEST(FusedForward, RowWithoutValidKeysStaysFinite) {
  SRPose model(testing::SmallOptions(), 32);
  model->eval();
  PoseInput in = testing::RandomInput(2, 20, 30, 32);
  in.mask1 = torch::ones({2, 30}, torch::kBool);
  in.mask1[1].fill_(false);  // view 1 of pair 1 has no valid keypoint
  const PoseOutput plain = model->forward(in);
  torch::NoGradGuard no_grad;
  const PoseOutput fused = model->forward(in);
  EXPECT_TRUE(torch::isfinite(fused.rotation).all().item<bool>());
  ExpectClose(fused, plain, 1e-5, false);
}

}  // namespace
}  // namespace srpose
