#include "srpose/datasets/synthetic/raster.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

namespace srpose::synthetic {
namespace {

struct CamVertex {
  Eigen::Vector3d p;  // camera frame
  Eigen::Vector2d uv;
};

// a x + b y + c over the pixel plane.
struct Linear {
  double a = 0, b = 0, c = 0;
  double At(double x, double y) const { return a * x + b * y + c; }
};

// One screen-space triangle: 1/z, u/z and v/z are linear in pixel coordinates.
struct ScreenTriangle {
  Linear inv_z, u_over_z, v_over_z;
  int surface = 0;
  float colour[3] = {1, 1, 1};  // B, G, R multipliers: tint x shade
};

struct Frame {
  int width = 0, height = 0;
  std::vector<float> inv_z;   // 0: empty
  std::vector<int> triangle;  // index in the ScreenTriangle list, -1: empty
};

// Sutherland-Hodgman against z >= kNearPlane; returns the vertex count (0, 3 or 4).
int ClipNear(const CamVertex (&in)[3], CamVertex (&out)[4]) {
  int n = 0;
  for (int i = 0; i < 3; ++i) {
    const CamVertex& a = in[i];
    const CamVertex& b = in[(i + 1) % 3];
    const bool a_in = a.p.z() >= kNearPlane, b_in = b.p.z() >= kNearPlane;
    if (a_in) out[n++] = a;
    if (a_in != b_in) {
      const double s = (kNearPlane - a.p.z()) / (b.p.z() - a.p.z());
      out[n++] = {a.p + s * (b.p - a.p), a.uv + s * (b.uv - a.uv)};
    }
  }
  return n;
}

// Linear function through the values q at the three screen points.
Linear Interpolant(const Eigen::Vector2d (&s)[3], const double (&q)[3], double area2) {
  Linear f;
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector2d& p1 = s[(i + 1) % 3];
    const Eigen::Vector2d& p2 = s[(i + 2) % 3];
    f.a += q[i] * (p1.y() - p2.y()) / area2;
    f.b += q[i] * (p2.x() - p1.x()) / area2;
    f.c += q[i] * (p1.x() * p2.y() - p2.x() * p1.y()) / area2;
  }
  return f;
}

// Row span [lo, hi] where the barycentric weight `w` (linear) is >= -eps.
void NarrowSpan(const Linear& w, double y, double* lo, double* hi) {
  constexpr double kEps = 1e-9;
  const double r = w.b * y + w.c + kEps;
  if (w.a > 0)
    *lo = std::max(*lo, -r / w.a);
  else if (w.a < 0)
    *hi = std::min(*hi, -r / w.a);
  else if (r < 0)
    *hi = -1;
}

void Rasterise(const CamVertex& v0, const CamVertex& v1, const CamVertex& v2,
               const Eigen::Matrix3d& K, ScreenTriangle tri, std::vector<ScreenTriangle>* triangles,
               Frame* frame) {
  const CamVertex* v[3] = {&v0, &v1, &v2};
  Eigen::Vector2d s[3];
  double iz[3], uz[3], vz[3];
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d x = K * (v[i]->p / v[i]->p.z());
    s[i] = x.head<2>();
    iz[i] = 1 / v[i]->p.z();
    uz[i] = v[i]->uv.x() * iz[i];
    vz[i] = v[i]->uv.y() * iz[i];
  }
  const double area2 =
      (s[1] - s[0]).x() * (s[2] - s[0]).y() - (s[2] - s[0]).x() * (s[1] - s[0]).y();
  if (std::fabs(area2) < 1e-10) return;
  const double one[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  const Linear w[3] = {Interpolant(s, one[0], area2), Interpolant(s, one[1], area2),
                       Interpolant(s, one[2], area2)};
  tri.inv_z = Interpolant(s, iz, area2);
  tri.u_over_z = Interpolant(s, uz, area2);
  tri.v_over_z = Interpolant(s, vz, area2);
  const int index = static_cast<int>(triangles->size());
  triangles->push_back(tri);
  const double ymin = std::min({s[0].y(), s[1].y(), s[2].y()});
  const double ymax = std::max({s[0].y(), s[1].y(), s[2].y()});
  const int y0 = std::max(0, static_cast<int>(std::ceil(ymin)));
  const int y1 = std::min(frame->height - 1, static_cast<int>(std::floor(ymax)));
  for (int y = y0; y <= y1; ++y) {
    double lo = 0, hi = frame->width - 1;
    for (const Linear& wi : w) NarrowSpan(wi, y, &lo, &hi);
    const int x0 = static_cast<int>(std::ceil(lo)), x1 = static_cast<int>(std::floor(hi));
    float* depth_row = frame->inv_z.data() + static_cast<size_t>(y) * frame->width;
    int* tri_row = frame->triangle.data() + static_cast<size_t>(y) * frame->width;
    const double row = tri.inv_z.b * y + tri.inv_z.c;
    for (int x = x0; x <= x1; ++x) {
      const float value = static_cast<float>(tri.inv_z.a * x + row);
      if (value > depth_row[x]) {
        depth_row[x] = value;
        tri_row[x] = index;
      }
    }
  }
}

float Shade(const Triangle& t, const RenderStyle& style) {
  const Eigen::Vector3d n = (t.p[1] - t.p[0]).cross(t.p[2] - t.p[0]);
  const double len = n.norm();
  const double cosine = len > 0 ? std::fabs(n.dot(style.light_world)) / len : 1.0;
  return static_cast<float>(style.gain * (style.ambient + (1 - style.ambient) * cosine));
}

void RasteriseMesh(const Mesh& mesh, const PinholeCamera& camera, const RenderStyle& style,
                   std::vector<ScreenTriangle>* triangles, Frame* frame) {
  for (const Triangle& t : mesh.triangles) {
    CamVertex in[3], clipped[4];
    for (int k = 0; k < 3; ++k) in[k] = {camera.cam_from_world(t.p[k]), t.uv[k].cast<double>()};
    const int n = ClipNear(in, clipped);
    if (n < 3) continue;
    ScreenTriangle tri;
    tri.surface = t.surface;
    const float shade = Shade(t, style);
    for (int k = 0; k < 3; ++k) tri.colour[k] = shade * mesh.surfaces[t.surface].tint[k];
    Rasterise(clipped[0], clipped[1], clipped[2], camera.K, tri, triangles, frame);
    if (n == 4) Rasterise(clipped[0], clipped[2], clipped[3], camera.K, tri, triangles, frame);
  }
}

// log2(x) for x >= 1 from the float's exponent and a linear mantissa (error < 0.09).
inline float FastLog2(float x) {
  uint32_t bits;
  std::memcpy(&bits, &x, sizeof(bits));
  return static_cast<float>(bits) * (1.0f / (1 << 23)) - 127.0f;
}

// A ScreenTriangle reduced to what shading needs, in float.
struct ShadingTriangle {
  float iz[3], uz[3], vz[3];  // a, b, c of 1/z, u/z, v/z
  float colour[3];
  const Texture* texture;
  uchar object;
};

ShadingTriangle ForShading(const ScreenTriangle& t, const Mesh& mesh, const TextureBank& bank) {
  ShadingTriangle s;
  const Linear* f[3] = {&t.inv_z, &t.u_over_z, &t.v_over_z};
  float* out[3] = {s.iz, s.uz, s.vz};
  for (int i = 0; i < 3; ++i) {
    out[i][0] = static_cast<float>(f[i]->a);
    out[i][1] = static_cast<float>(f[i]->b);
    out[i][2] = static_cast<float>(f[i]->c);
  }
  for (int k = 0; k < 3; ++k) s.colour[k] = t.colour[k];
  const Surface& surface = mesh.surfaces[t.surface];
  s.texture = &bank.at(surface.texture);
  s.object = static_cast<uchar>(surface.object);
  return s;
}

// Texture level of detail: log2 of the larger screen-space uv derivative (texels / pixel),
// from the exact derivatives of u = (u/z) / (1/z).
inline float LevelOfDetail(const ShadingTriangle& t, float z, float u, float v) {
  const float dudx = (t.uz[0] - u * t.iz[0]) * z, dvdx = (t.vz[0] - v * t.iz[0]) * z;
  const float dudy = (t.uz[1] - u * t.iz[1]) * z, dvdy = (t.vz[1] - v * t.iz[1]) * z;
  const float rho2 = std::max(dudx * dudx + dvdx * dvdx, dudy * dudy + dvdy * dvdy);
  return rho2 > 1 ? 0.5f * FastLog2(rho2) : 0.0f;
}

void ShadeRow(const ShadingTriangle* triangles, const int* tri_row, const float* inv_z_row,
              int width, int y, cv::Vec3b* image_row, float* depth_row, uchar* mask_row) {
  const float fy = static_cast<float>(y);
  for (int x = 0; x < width; ++x) {
    if (tri_row[x] < 0) continue;
    const ShadingTriangle& t = triangles[tri_row[x]];
    const float fx = static_cast<float>(x);
    const float z = 1.0f / inv_z_row[x];  // the z-buffer holds this triangle's 1/z
    const float u = (t.uz[0] * fx + t.uz[1] * fy + t.uz[2]) * z;
    const float v = (t.vz[0] * fx + t.vz[1] * fy + t.vz[2]) * z;
    const uint32_t texel = SampleTexture(*t.texture, u, v, LevelOfDetail(t, z, u, v));
    for (int k = 0; k < 3; ++k)
      image_row[x][k] =
          cv::saturate_cast<uchar>(static_cast<float>((texel >> (8 * k)) & 0xFF) * t.colour[k]);
    depth_row[x] = z;
    mask_row[x] = t.object;
  }
}

void ShadePixels(const Frame& frame, const std::vector<ScreenTriangle>& triangles, const Mesh& mesh,
                 const TextureBank& bank, RenderedView* out) {
  std::vector<ShadingTriangle> shading;
  shading.reserve(triangles.size());
  for (const ScreenTriangle& t : triangles) shading.push_back(ForShading(t, mesh, bank));
  for (int y = 0; y < frame.height; ++y) {
    const size_t offset = static_cast<size_t>(y) * frame.width;
    ShadeRow(shading.data(), frame.triangle.data() + offset, frame.inv_z.data() + offset,
             frame.width, y, out->image.ptr<cv::Vec3b>(y), out->depth.ptr<float>(y),
             out->object_mask.ptr<uchar>(y));
  }
}

void AddNoise(const RenderStyle& style, cv::Mat* image) {
  if (style.noise_sigma <= 0) return;
  cv::Mat noise(image->size(), CV_16SC3);
  cv::RNG rng(style.noise_seed);
  rng.fill(noise, cv::RNG::NORMAL, 0, style.noise_sigma);
  cv::Mat sum;
  image->convertTo(sum, CV_16SC3);
  sum += noise;
  sum.convertTo(*image, CV_8UC3);
}

}  // namespace

RenderedView Render(const Mesh& mesh, const PinholeCamera& camera, const TextureBank& bank,
                    const RenderStyle& style) {
  Frame frame;
  frame.width = camera.width;
  frame.height = camera.height;
  const size_t n = static_cast<size_t>(camera.width) * camera.height;
  frame.inv_z.assign(n, 0.0f);
  frame.triangle.assign(n, -1);
  std::vector<ScreenTriangle> triangles;
  triangles.reserve(mesh.triangles.size() * 2);
  RasteriseMesh(mesh, camera, style, &triangles, &frame);
  RenderedView out;
  out.image = cv::Mat::zeros(camera.height, camera.width, CV_8UC3);
  out.depth = cv::Mat::zeros(camera.height, camera.width, CV_32F);
  out.object_mask = cv::Mat::zeros(camera.height, camera.width, CV_8U);
  ShadePixels(frame, triangles, mesh, bank, &out);
  AddNoise(style, &out.image);
  return out;
}

}  // namespace srpose::synthetic
