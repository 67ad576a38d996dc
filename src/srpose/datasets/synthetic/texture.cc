#include "srpose/datasets/synthetic/texture.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>

#include "srpose/datasets/synthetic/random.h"

namespace srpose::synthetic {
namespace {

cv::Scalar HsvColour(double h, double s, double v) {
  const double c = v * s;
  const double hp = std::fmod(h, 360.0) / 60.0;
  const double x = c * (1 - std::fabs(std::fmod(hp, 2.0) - 1));
  double r = 0, g = 0, b = 0;
  if (hp < 1)
    r = c, g = x;
  else if (hp < 2)
    r = x, g = c;
  else if (hp < 3)
    g = c, b = x;
  else if (hp < 4)
    g = x, b = c;
  else if (hp < 5)
    r = x, b = c;
  else
    r = c, b = x;
  const double m = v - c;
  return cv::Scalar(255 * (b + m), 255 * (g + m), 255 * (r + m));
}

cv::Scalar RandomColour(Rng& rng) {
  return HsvColour(rng.Uniform(0, 360), rng.Uniform(0, 1), rng.Uniform(0.12, 1));
}

// Periodic value noise in [0, 1]: a grid x grid lattice of uniform values, cubic upsampling
// with wrap-around so that the result tiles.
cv::Mat1f TilingNoise(int size, int grid, Rng& rng) {
  cv::Mat1f cells(grid, grid);
  for (int y = 0; y < grid; ++y)
    for (int x = 0; x < grid; ++x) cells(y, x) = static_cast<float>(rng.Uniform(0, 1));
  const int pad = 2;
  const int scale = size / grid;
  cv::Mat1f padded, up;
  cv::copyMakeBorder(cells, padded, pad, pad, pad, pad, cv::BORDER_WRAP);
  cv::resize(padded, up, cv::Size((grid + 2 * pad) * scale, (grid + 2 * pad) * scale), 0, 0,
             cv::INTER_CUBIC);
  return up(cv::Rect(pad * scale, pad * scale, size, size)).clone();
}

// Sum of octaves from a coarse lattice (4) down to `finest` cells, normalised to [0, 1].
cv::Mat1f FractalNoise(int size, int finest, double persistence, Rng& rng) {
  cv::Mat1f sum = cv::Mat1f::zeros(size, size);
  double amplitude = 1.0;
  for (int grid = 4; grid <= finest; grid *= 2, amplitude *= persistence)
    sum += TilingNoise(size, grid, rng) * amplitude;
  cv::normalize(sum, sum, 0, 1, cv::NORM_MINMAX);
  return sum;
}

// Base layer: fractal noise mapped through a random three-colour palette.
cv::Mat3b NoiseLayer(int size, Rng& rng) {
  const cv::Mat1f n = FractalNoise(size, size / 4, rng.Uniform(0.45, 0.75), rng);
  const cv::Scalar c[3] = {RandomColour(rng), RandomColour(rng), RandomColour(rng)};
  cv::Mat3b out(size, size);
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const float t = n(y, x) * 2;
      const int i = t < 1 ? 0 : 1;
      const float a = t - i;
      for (int k = 0; k < 3; ++k)
        out(y, x)[k] = cv::saturate_cast<uchar>((1 - a) * c[i][k] + a * c[i + 1][k]);
    }
  }
  return out;
}

// Periodic pattern blended over the image: checker, stripes, bricks or tile grid.
void DrawPattern(cv::Mat3b* image, Rng& rng) {
  const int size = image->cols;
  const int kind = rng.Int(0, 4);
  if (kind == 4) return;  // no pattern
  const int period = size / (1 << rng.Int(1, 5));
  const cv::Scalar colour = RandomColour(rng);
  const float alpha = static_cast<float>(rng.Uniform(0.3, 0.85));
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      bool on = false;
      if (kind == 0) on = ((x / period) + (y / period)) % 2 == 0;
      if (kind == 1) on = ((x + y) % period) < period / 2;
      if (kind == 2) {
        const int row = y / (period / 2 + 1);
        const int shift = (row % 2) * period / 2;
        on = (y % (period / 2 + 1)) < 3 || ((x + shift) % period) < 3;
      }
      if (kind == 3) on = (x % period) < 3 || (y % period) < 3;
      if (!on) continue;
      for (int k = 0; k < 3; ++k)
        (*image)(y, x)[k] =
            cv::saturate_cast<uchar>((1 - alpha) * (*image)(y, x)[k] + alpha * colour[k]);
    }
  }
}

// Calls draw(offset) for every copy of a shape with bounding box `box` that overlaps the
// tile, so shapes crossing a border wrap around.
template <class Draw>
void DrawWrapped(int size, const cv::Rect& box, Draw draw) {
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      const cv::Point offset(dx * size, dy * size);
      if (((box + offset) & cv::Rect(0, 0, size, size)).area() > 0) draw(offset);
    }
  }
}

void DrawShape(cv::Mat3b* image, Rng& rng) {
  const int size = image->cols;
  const double r = rng.LogUniform(2.5, size / 6.0);
  const cv::Point2d c(rng.Uniform(0, size), rng.Uniform(0, size));
  const cv::Scalar colour = RandomColour(rng);
  const int kind = rng.Int(0, 4);
  const int thickness = rng.Chance(0.6) ? cv::FILLED : rng.Int(1, 4);
  std::vector<cv::Point> poly;
  const int corners = kind == 1 ? 4 : rng.Int(3, 7);
  const double phase = rng.Uniform(0, 2 * M_PI);
  for (int i = 0; i < corners; ++i) {
    const double a = phase + 2 * M_PI * i / corners + (kind == 1 ? 0 : rng.Uniform(-0.4, 0.4));
    const double rr = kind == 1 ? r : r * rng.Uniform(0.4, 1.0);
    poly.emplace_back(cvRound(c.x + rr * std::cos(a)), cvRound(c.y + rr * std::sin(a)));
  }
  const double axis2 = r * rng.Uniform(0.2, 1.0);
  const double angle = rng.Uniform(0, 180);
  const cv::Point end(cvRound(c.x + 2 * r * std::cos(phase)),
                      cvRound(c.y + 2 * r * std::sin(phase)));
  const int line_width = rng.Int(1, 5);
  const cv::Rect box(cvRound(c.x - 2 * r) - 6, cvRound(c.y - 2 * r) - 6, cvRound(4 * r) + 12,
                     cvRound(4 * r) + 12);
  DrawWrapped(size, box, [&](const cv::Point& o) {
    const cv::Point co(cvRound(c.x) + o.x, cvRound(c.y) + o.y);
    if (kind == 0) {
      cv::circle(*image, co, cvRound(r), colour, thickness, cv::LINE_AA);
    } else if (kind == 3) {
      cv::ellipse(*image, co, cv::Size(cvRound(r), cvRound(axis2)), angle, 0, 360, colour,
                  thickness, cv::LINE_AA);
    } else if (kind == 4) {
      cv::line(*image, co, end + o, colour, line_width, cv::LINE_AA);
    } else {
      std::vector<cv::Point> moved(poly);
      for (auto& p : moved) p += o;
      if (thickness == cv::FILLED) {
        cv::fillPoly(*image, std::vector<std::vector<cv::Point>>{moved}, colour, cv::LINE_AA);
      } else {
        cv::polylines(*image, moved, true, colour, thickness, cv::LINE_AA);
      }
    }
  });
}

void DrawGlyphs(cv::Mat3b* image, Rng& rng) {
  static constexpr char kChars[] = "ABCDEFGHJKLMNPQRSTUVWXYZabdefghkmnqrty0123456789#%&@$?";
  static constexpr int kFonts[] = {cv::FONT_HERSHEY_SIMPLEX,        cv::FONT_HERSHEY_DUPLEX,
                                   cv::FONT_HERSHEY_COMPLEX,        cv::FONT_HERSHEY_TRIPLEX,
                                   cv::FONT_HERSHEY_SCRIPT_SIMPLEX, cv::FONT_HERSHEY_PLAIN};
  const int size = image->cols;
  std::string text;
  const int length = rng.Int(2, 8);
  for (int i = 0; i < length; ++i) text += kChars[rng.Int(0, sizeof(kChars) - 2)];
  const int font = kFonts[rng.Int(0, 5)];
  const double scale = rng.LogUniform(0.35, 2.2) * size / 512.0;
  const int thickness = rng.Int(1, 3);
  const cv::Scalar colour = RandomColour(rng);
  const cv::Point origin(rng.Int(0, size - 1), rng.Int(0, size - 1));
  int baseline = 0;
  const cv::Size extent = cv::getTextSize(text, font, scale, thickness, &baseline);
  const cv::Rect box(origin.x - 2, origin.y - extent.height - 2, extent.width + 4,
                     extent.height + baseline + 4);
  DrawWrapped(size, box, [&](const cv::Point& o) {
    cv::putText(*image, text, origin + o, font, scale, colour, thickness, cv::LINE_AA);
  });
}

// Multiplies by fine periodic noise so that flat shape interiors keep some texture.
void ModulateFineNoise(cv::Mat3b* image, Rng& rng) {
  const int size = image->cols;
  const cv::Mat1f n = FractalNoise(size, size / 2, 0.8, rng);
  const float depth = static_cast<float>(rng.Uniform(0.15, 0.45));
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x)
      for (int k = 0; k < 3; ++k)
        (*image)(y, x)[k] =
            cv::saturate_cast<uchar>((*image)(y, x)[k] * (1 - depth + 2 * depth * n(y, x)));
}

// Gaussian pyramid with wrap-around borders, down to 4 x 4.
std::vector<cv::Mat> WrapPyramid(const cv::Mat& base) {
  std::vector<cv::Mat> levels = {base};
  const int pad = 4;
  while (levels.back().cols > 4) {
    cv::Mat padded, down;
    cv::copyMakeBorder(levels.back(), padded, pad, pad, pad, pad, cv::BORDER_WRAP);
    cv::pyrDown(padded, down);
    const int n = levels.back().cols / 2;
    levels.push_back(down(cv::Rect(pad / 2, pad / 2, n, n)).clone());
  }
  return levels;
}

cv::Mat Tile(const cv::Mat& level) {
  const int n = level.cols;
  cv::Mat tiled(1, n * n, CV_32SC1);
  uint32_t* out = tiled.ptr<uint32_t>();
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) out[internal::TiledIndex(x, y, n)] = level.ptr<uint32_t>(y)[x];
  return tiled;
}

}  // namespace

Texture MakeProceduralTexture(int size, double detail, uint64_t seed) {
  Rng rng(seed);
  cv::Mat3b image = NoiseLayer(size, rng);
  DrawPattern(&image, rng);
  const double area = (size / 512.0) * (size / 512.0);
  const int shapes = static_cast<int>(detail * area * rng.Uniform(60, 160));
  for (int i = 0; i < shapes; ++i) DrawShape(&image, rng);
  const int glyphs = static_cast<int>(detail * area * rng.Uniform(6, 20));
  for (int i = 0; i < glyphs; ++i) DrawGlyphs(&image, rng);
  ModulateFineNoise(&image, rng);
  cv::Mat bgra;
  cv::cvtColor(image, bgra, cv::COLOR_BGR2BGRA);
  Texture texture{WrapPyramid(bgra), {}};
  for (const cv::Mat& level : texture.levels) texture.tiled.push_back(Tile(level));
  return texture;
}

TextureBank::TextureBank(int count, int size, double detail, uint64_t seed) {
  textures_.reserve(count);
  for (int i = 0; i < count; ++i)
    textures_.push_back(MakeProceduralTexture(size, detail, Mix64(seed + i)));
}

}  // namespace srpose::synthetic
