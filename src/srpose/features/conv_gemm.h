// 3x3 convolutions as matrix products over oneDNN's sgemm (dnnl_sgemm), for float32
// inference on the CPU (detector.cpu_conv, docs/PERFORMANCE.md "SuperPoint's convolutions
// as products"). Maps are NHWC with a one-pixel zero border, stored flat per image, so that
// for output row band [y0, y0 + R) and tap (ky, kx) the input pixels of all R (W + 2)
// border-wide outputs are one contiguous [R (W + 2), C] matrix: a 3x3 convolution is nine
// accumulating products [R (W + 2), C] x [C, C_out] with no patch matrix (the two border
// columns of each row are computed and thrown away). Narrow inputs (C < 16) gather the
// nine taps into one [R (W + 2), 9 C] patch instead. Bias, ReLU and an optional 2x2 max
// pool are applied to each band while it is in cache, written straight into the next
// convolution's bordered map. Bands run on a WorkerPool of serial workers: dnnl_sgemm
// threads with the calling thread's OpenMP count, so each worker's products are
// single-threaded without touching a process-wide setting (OpenBLAS's thread count is one,
// and changing it would change the rounding of products other threads run meanwhile).
#pragma once

#include <torch/types.h>

#include <cstdint>

#include "srpose/core/worker_pool.h"

namespace srpose::features {

// B images of H x W pixels and C channels, NHWC, with a zero border of `pad` (0 or 1)
// pixels; image b starts at data[b]. A bordered image holds (H + 2) (W + 2) + 2 pixels:
// the last two (zero) are read by the last band's discarded border outputs.
struct NhwcMap {
  torch::Tensor data;  // [B, ImageFloats()] float32
  int64_t B = 0, H = 0, W = 0, C = 0, pad = 0;

  int64_t RowPixels() const { return W + 2 * pad; }
  int64_t ImageFloats() const { return ((H + 2 * pad) * RowPixels() + 2 * pad) * C; }
  float* Image(int64_t b) const { return data.data_ptr<float>() + b * ImageFloats(); }
  // Pixel (y, x) of the interior (0 <= y < H, 0 <= x < W) of image b.
  float* Pixel(int64_t b, int64_t y, int64_t x) const {
    return Image(b) + ((y + pad) * RowPixels() + x + pad) * C;
  }
};

// A map with its border (and tail) zeroed and its interior left to be written.
NhwcMap NewMap(int64_t B, int64_t H, int64_t W, int64_t C, int64_t pad);
// A bordered copy of x [B, C, H, W] (float32, any memory layout).
NhwcMap BorderedMap(const torch::Tensor& x);
// The interior as a float32 [B, C, H, W] tensor in channels-last layout: a view of the
// map's storage when pad is 0, a copy otherwise.
torch::Tensor AsNchw(const NhwcMap& map);

// A 3x3 convolution's weight [C_out, C_in, 3, 3] as nine [C_in, C_out] tap matrices
// (tap ky 3 + kx), or as one [9 C_in, C_out] patch matrix for narrow inputs.
struct Conv3x3Weights {
  torch::Tensor taps;  // [9, C_in, C_out], or [9 C_in, C_out] when `patch`
  torch::Tensor bias;  // [C_out]
  int64_t in = 0, out = 0;
  bool patch = false;
};
Conv3x3Weights PackConv3x3(const torch::Tensor& weight, const torch::Tensor& bias);

// out's interior = max(0, conv3x3(in) + bias), 2x2 max-pooled (floor, as max_pool2d) when
// `pool`. `in` must have pad 1; `out` must be B x H x W (H / 2 x W / 2 pooled) x C_out.
// `workers`: serial-ops workers for the bands; null runs them on the calling thread.
void Conv3x3Relu(const NhwcMap& in, const Conv3x3Weights& w, bool pool, const NhwcMap& out,
                 WorkerPool* workers);

// Whether the LibTorch in this process exposes oneDNN's sgemm (Debian's links libdnnl).
bool HasGemmConvolutions();

}  // namespace srpose::features
