// Procedural, seamlessly tiling textures with mip pyramids, for the synthetic renderer.
//
// A texture is generated from multi-octave value noise, a periodic pattern (checker,
// stripes, bricks, tiles), random shapes (discs, boxes, polygons, lines) and glyph strings,
// so that keypoint detectors find structure at every scale. Texture coordinates are in
// level-0 texels with the texel centre at integer coordinates; they wrap around.
#pragma once

#include <algorithm>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

namespace srpose::synthetic {

// Mip levels are stored in 4 x 4 texel tiles (64 bytes, one cache line each) so that a
// bilinear footprint touches one line whatever the direction the scanline walks the texture.
struct Texture {
  std::vector<cv::Mat> levels;  // CV_8UC4 BGRA (A unused), level l is (size >> l) square
  std::vector<cv::Mat> tiled;   // the same texels as packed uint32, 4 x 4 tiles, row-major

  int size() const { return levels.empty() ? 0 : levels[0].cols; }
};

// One tiling texture of `size` (power of two) texels; `detail` scales shape and glyph counts.
Texture MakeProceduralTexture(int size, double detail, uint64_t seed);

// Filtered sample at level-0 texel coordinates (u, v) and level of detail `lod` >= 0 (log2
// of texels per pixel): bilinear within a level, blended across the two nearest levels in
// the middle half of the interval ("brilinear"), 8-bit weights. Returns the packed texel
// B | G << 8 | R << 16. Inline: it runs once per rendered pixel.
inline uint32_t SampleTexture(const Texture& texture, float u, float v, float lod);

// Immutable set of textures shared by all renders of one dataset split.
class TextureBank {
 public:
  TextureBank(int count, int size, double detail, uint64_t seed);
  int count() const { return static_cast<int>(textures_.size()); }
  int size() const { return textures_.empty() ? 0 : textures_[0].size(); }
  const Texture& at(int i) const { return textures_.at(i); }

 private:
  std::vector<Texture> textures_;
};

namespace internal {

// Per-lane blend of two packed BGRA texels, weight w of b in [0, 256]: the B / R and G / A
// bytes are processed as two pairs of 16-bit lanes.
inline uint32_t Lerp(uint32_t a, uint32_t b, uint32_t w) {
  const uint32_t rb = ((a & 0x00FF00FFu) * (256 - w) + (b & 0x00FF00FFu) * w) >> 8;
  const uint32_t ga = (((a >> 8) & 0x00FF00FFu) * (256 - w) + ((b >> 8) & 0x00FF00FFu) * w) >> 8;
  return (rb & 0x00FF00FFu) | ((ga & 0x00FF00FFu) << 8);
}

// Index of texel (x, y) in a tiled level of width n (power of two >= 4).
inline int TiledIndex(int x, int y, int n) {
  return ((((y >> 2) * (n >> 2)) + (x >> 2)) << 4) | ((y & 3) << 2) | (x & 3);
}

// Bilinear sample of a tiled level at fixed-point coordinates (8 fractional bits).
inline uint32_t Bilinear(const cv::Mat& tiled, int n, int fu, int fv) {
  const int mask = n - 1;
  const int x0 = (fu >> 8) & mask, y0 = (fv >> 8) & mask;
  const int x1 = (x0 + 1) & mask, y1 = (y0 + 1) & mask;
  const uint32_t wx = fu & 0xFF, wy = fv & 0xFF;
  const uint32_t* t = reinterpret_cast<const uint32_t*>(tiled.data);
  return Lerp(Lerp(t[TiledIndex(x0, y0, n)], t[TiledIndex(x1, y0, n)], wx),
              Lerp(t[TiledIndex(x0, y1, n)], t[TiledIndex(x1, y1, n)], wx), wy);
}

}  // namespace internal

inline uint32_t SampleTexture(const Texture& texture, float u, float v, float lod) {
  using internal::Bilinear;
  const int last = static_cast<int>(texture.tiled.size()) - 1;
  lod = std::min(std::max(lod, 0.0f), static_cast<float>(last));
  const int l0 = static_cast<int>(lod);
  const float blend = std::min(std::max(2.0f * (lod - l0) - 0.5f, 0.0f), 1.0f);
  const uint32_t frac = static_cast<uint32_t>(blend * 256);
  // Fixed point, 8 fractional bits at level 0; level l shifts by l (arithmetic shift floors).
  constexpr float kLimit = 1 << 22;
  const int fu = static_cast<int>(std::min(std::max(u, -kLimit), kLimit) * 256.0f);
  const int fv = static_cast<int>(std::min(std::max(v, -kLimit), kLimit) * 256.0f);
  const int n = texture.size() >> l0;
  if (frac == 0 || l0 == last) return Bilinear(texture.tiled[l0], n, fu >> l0, fv >> l0);
  const uint32_t coarse = Bilinear(texture.tiled[l0 + 1], n / 2, fu >> (l0 + 1), fv >> (l0 + 1));
  if (frac >= 256) return coarse;
  return internal::Lerp(Bilinear(texture.tiled[l0], n, fu >> l0, fv >> l0), coarse, frac);
}

}  // namespace srpose::synthetic
