#include "srpose/features/conv_gemm.h"

#include <torch/torch.h>

#include <algorithm>

#include "srpose/core/error.h"
#include "srpose/core/onednn.h"

namespace srpose::features {
namespace {

// Output pixels per band: [2048, 64] x [64, 64] products run at ~93% of a core's sgemm rate
// on Zen 3 (oneDNN's and OpenBLAS's alike), a band's product (2048 x 64..512 floats) in cache.
constexpr int64_t kBandPixels = 2048;
// Below this many input channels a tap's product is too thin: gather a patch matrix.
constexpr int64_t kPatchBelow = 16;

int64_t BandRows(int64_t H, int64_t row_pixels, bool pool) {
  int64_t rows = std::max<int64_t>(1, kBandPixels / row_pixels);
  if (pool) rows = std::max<int64_t>(2, rows & ~int64_t{1});
  return std::min(rows, pool ? std::max<int64_t>(2, H & ~int64_t{1}) : H);
}

// c [m, n] = a [m, k] b [k, n] (+ c when `accumulate`), row-major with leading dimensions.
void Sgemm(int64_t m, int64_t n, int64_t k, const float* a, int64_t lda, const float* b,
           bool accumulate, float* c) {
  OneDnnSgemm('N', 'N', m, n, k, 1.0f, a, lda, b, n, accumulate ? 1.0f : 0.0f, c, n);
}

// product [P, C_out] = conv3x3 (no bias) of the P = rows (W + 2) border-wide outputs from
// `first`, the bordered input pixel of the band's first output's (0, 0) tap.
void BandProduct(const NhwcMap& in, const Conv3x3Weights& w, const float* first, int64_t P,
                 float* patch, float* product) {
  const int64_t Wp = in.RowPixels(), C = in.C;
  const float* taps = w.taps.data_ptr<float>();
  if (w.patch) {
    for (int64_t q = 0; q < P; ++q) {
      for (int64_t t = 0; t < 9; ++t) {
        const float* src = first + (q + (t / 3) * Wp + t % 3) * C;
        std::copy(src, src + C, patch + (q * 9 + t) * C);
      }
    }
    Sgemm(P, w.out, 9 * C, patch, 9 * C, taps, false, product);
    return;
  }
  for (int64_t t = 0; t < 9; ++t) {
    Sgemm(P, w.out, C, first + ((t / 3) * Wp + t % 3) * C, C, taps + t * C * w.out, t > 0, product);
  }
}

// out's interior rows [y0, y0 + rows) of image b = max(0, the band's product + bias).
void WriteRelu(const float* product, const float* bias, int64_t Wp, int64_t rows,
               const NhwcMap& out, int64_t b, int64_t y0) {
  const int64_t C = out.C;
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t x = 0; x < out.W; ++x) {
      const float* p = product + (r * Wp + x) * C;
      float* o = out.Pixel(b, y0 + r, x);
      for (int64_t c = 0; c < C; ++c) o[c] = std::max(p[c] + bias[c], 0.0f);
    }
  }
}

// out's interior rows [y0 / 2, (y0 + rows) / 2) = max(0, 2x2 maxima of the band's product
// + bias): the bias after the maximum, which rounding cannot reorder (x + b is monotonic).
void WritePooledRelu(const float* product, const float* bias, int64_t Wp, int64_t rows,
                     const NhwcMap& out, int64_t b, int64_t y0) {
  const int64_t C = out.C;
  for (int64_t r = 0; r + 1 < rows; r += 2) {
    for (int64_t x = 0; x < out.W; ++x) {
      const float* p00 = product + (r * Wp + 2 * x) * C;
      const float* p10 = p00 + Wp * C;
      float* o = out.Pixel(b, (y0 + r) / 2, x);
      for (int64_t c = 0; c < C; ++c) {
        const float m = std::max(std::max(p00[c], p00[c + C]), std::max(p10[c], p10[c + C]));
        o[c] = std::max(m + bias[c], 0.0f);
      }
    }
  }
}

}  // namespace

NhwcMap NewMap(int64_t B, int64_t H, int64_t W, int64_t C, int64_t pad) {
  NhwcMap m;
  m.B = B, m.H = H, m.W = W, m.C = C, m.pad = pad;
  m.data = torch::empty({B, m.ImageFloats()}, torch::kFloat32);
  if (pad == 0) return m;
  const int64_t Wp = m.RowPixels();
  for (int64_t b = 0; b < B; ++b) {
    float* image = m.Image(b);
    std::fill(image, image + Wp * C, 0.0f);  // top row
    for (int64_t y = 1; y <= H; ++y) {       // left and right columns
      std::fill(image + y * Wp * C, image + (y * Wp + 1) * C, 0.0f);
      std::fill(image + ((y + 1) * Wp - 1) * C, image + (y + 1) * Wp * C, 0.0f);
    }
    std::fill(image + (H + 1) * Wp * C, image + m.ImageFloats(), 0.0f);  // bottom row, tail
  }
  return m;
}

NhwcMap BorderedMap(const torch::Tensor& x) {
  SRPOSE_CHECK(x.dim() == 4 && x.scalar_type() == torch::kFloat32 && x.is_cpu(),
               "BorderedMap: expected a float32 CPU tensor [B, C, H, W]");
  NhwcMap m = NewMap(x.size(0), x.size(2), x.size(3), x.size(1), 1);
  const int64_t Wp = m.RowPixels();
  for (int64_t b = 0; b < m.B; ++b) {
    const auto interior =
        torch::from_blob(m.Pixel(b, 0, 0), {m.H, m.W, m.C}, {Wp * m.C, m.C, 1}, torch::kFloat32);
    interior.copy_(x[b].permute({1, 2, 0}));
  }
  return m;
}

torch::Tensor AsNchw(const NhwcMap& map) {
  const int64_t Wp = map.RowPixels();
  const auto interior =
      map.data.as_strided({map.B, map.C, map.H, map.W}, {map.ImageFloats(), 1, Wp * map.C, map.C},
                          map.pad * (Wp + 1) * map.C);
  return map.pad == 0 ? interior : interior.contiguous(torch::MemoryFormat::ChannelsLast);
}

Conv3x3Weights PackConv3x3(const torch::Tensor& weight, const torch::Tensor& bias) {
  SRPOSE_CHECK(weight.dim() == 4 && weight.size(2) == 3 && weight.size(3) == 3,
               "PackConv3x3: expected a [C_out, C_in, 3, 3] weight");
  Conv3x3Weights w;
  w.out = weight.size(0);
  w.in = weight.size(1);
  w.patch = w.in < kPatchBelow;
  // [C_out, C_in, ky, kx] -> [ky, kx, C_in, C_out]: tap t = 3 ky + kx, row ci.
  const auto taps = weight.detach().to(torch::kFloat32).permute({2, 3, 1, 0}).contiguous();
  w.taps = w.patch ? taps.view({9 * w.in, w.out}) : taps.view({9, w.in, w.out});
  w.bias = bias.detach().to(torch::kFloat32).contiguous();
  return w;
}

void Conv3x3Relu(const NhwcMap& in, const Conv3x3Weights& w, bool pool, const NhwcMap& out,
                 WorkerPool* workers) {
  SRPOSE_CHECK(HasGemmConvolutions(), "Conv3x3Relu: this LibTorch's oneDNN exports no dnnl_sgemm");
  SRPOSE_CHECK(in.pad == 1 && in.C == w.in && out.C == w.out && out.B == in.B &&
                   out.H == (pool ? in.H / 2 : in.H) && out.W == (pool ? in.W / 2 : in.W),
               "Conv3x3Relu: maps and weights do not fit");
  const int64_t Wp = in.RowPixels();
  const int64_t band = BandRows(in.H, Wp, pool);
  const int64_t used_rows = pool ? 2 * out.H : in.H;  // an odd last row pools into nothing
  const int64_t bands = (used_rows + band - 1) / band;
  const int slots = workers ? workers->size() : 1;
  const auto products = torch::empty({slots, band * Wp * w.out}, torch::kFloat32);
  const auto patches = torch::empty({slots, w.patch ? band * Wp * 9 * w.in : 0}, torch::kFloat32);
  const float* bias = w.bias.data_ptr<float>();
  const auto run = [&](int64_t task, int worker) {
    const int64_t b = task / bands, y0 = task % bands * band;
    const int64_t rows = std::min(band, used_rows - y0);
    float* product = products[worker].data_ptr<float>();
    BandProduct(in, w, in.Image(b) + y0 * Wp * in.C, rows * Wp, patches[worker].data_ptr<float>(),
                product);
    if (pool) {
      WritePooledRelu(product, bias, Wp, rows, out, b, y0);
    } else {
      WriteRelu(product, bias, Wp, rows, out, b, y0);
    }
  };
  const int64_t tasks = in.B * bands;
  if (!workers) {
    for (int64_t task = 0; task < tasks; ++task) run(task, 0);
    return;
  }
  workers->Run(tasks, run);
}

bool HasGemmConvolutions() { return HasOneDnnSgemm(); }

}  // namespace srpose::features
