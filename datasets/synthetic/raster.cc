#include "datasets/synthetic/raster.h"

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
    for (int k = 0; k < 3; ++k)
      in[k] = {camera.R_cam_from_world * t.p[k] + camera.t_cam_from_world, t.uv[k].cast<double>()};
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

// Texture level of detail: log2 of the larger screen-space uv derivative (texels / pixel).
float LevelOfDetail(const ScreenTriangle& t, double z, double u, double v) {
  const double dudx = (t.u_over_z.a - u * t.inv_z.a) * z;
  const double dvdx = (t.v_over_z.a - v * t.inv_z.a) * z;
  const double dudy = (t.u_over_z.b - u * t.inv_z.b) * z;
  const double dvdy = (t.v_over_z.b - v * t.inv_z.b) * z;
  const double rho2 = std::max(dudx * dudx + dvdx * dvdx, dudy * dudy + dvdy * dvdy);
  return rho2 > 1 ? 0.5f * FastLog2(static_cast<float>(rho2)) : 0.0f;
}

void ShadePixels(const Frame& frame, const std::vector<ScreenTriangle>& triangles, const Mesh& mesh,
                 const TextureBank& bank, RenderedView* out) {
  for (int y = 0; y < frame.height; ++y) {
    cv::Vec3b* image_row = out->image.ptr<cv::Vec3b>(y);
    float* depth_row = out->depth.ptr<float>(y);
    uchar* mask_row = out->object_mask.ptr<uchar>(y);
    for (int x = 0; x < frame.width; ++x) {
      const size_t i = static_cast<size_t>(y) * frame.width + x;
      if (frame.triangle[i] < 0) continue;
      const ScreenTriangle& t = triangles[frame.triangle[i]];
      const Surface& surface = mesh.surfaces[t.surface];
      const double z = 1.0 / t.inv_z.At(x, y);
      const double u = t.u_over_z.At(x, y) * z, v = t.v_over_z.At(x, y) * z;
      const uint32_t texel = SampleTexture(bank.at(surface.texture), static_cast<float>(u),
                                           static_cast<float>(v), LevelOfDetail(t, z, u, v));
      for (int k = 0; k < 3; ++k)
        image_row[x][k] =
            cv::saturate_cast<uchar>(static_cast<float>((texel >> (8 * k)) & 0xFF) * t.colour[k]);
      depth_row[x] = 1.0f / frame.inv_z[i];
      mask_row[x] = static_cast<uchar>(surface.object);
    }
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
