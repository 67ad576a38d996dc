// Procedural, seamlessly tiling textures with mip pyramids, for the synthetic renderer.
//
// A texture is generated from multi-octave value noise, a periodic pattern (checker,
// stripes, bricks, tiles), random shapes (discs, boxes, polygons, lines) and glyph strings,
// so that keypoint detectors find structure at every scale. Texture coordinates are in
// level-0 texels with the texel centre at integer coordinates; they wrap around.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

namespace srpose::synthetic {

struct Texture {
  std::vector<cv::Mat> levels;  // CV_8UC4 BGRA (A unused), level l is (size >> l) square

  int size() const { return levels.empty() ? 0 : levels[0].cols; }
};

// One tiling texture of `size` (power of two) texels; `detail` scales shape and glyph counts.
Texture MakeProceduralTexture(int size, double detail, uint64_t seed);

// Trilinear sample at level-0 texel coordinates (u, v) and level of detail `lod` >= 0
// (log2 of texels per pixel), 8-bit weights; returns the packed texel B | G << 8 | R << 16.
uint32_t SampleTexture(const Texture& texture, float u, float v, float lod);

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

}  // namespace srpose::synthetic
