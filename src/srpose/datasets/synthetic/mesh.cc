#include "srpose/datasets/synthetic/mesh.h"

#include <algorithm>
#include <cmath>

namespace srpose::synthetic {
namespace {

int AddSurface(const Material& material, Mesh* mesh) {
  mesh->surfaces.push_back(material.surface);
  return static_cast<int>(mesh->surfaces.size()) - 1;
}

// Texture coordinates of the planar point with in-plane metric coordinates (a, b).
Eigen::Vector2f PlanarUv(const Material& m, double a, double b) {
  const double c = std::cos(m.uv_angle), s = std::sin(m.uv_angle);
  const double u = m.texels_per_metre * (c * a - s * b) + m.uv_offset.x();
  const double v = m.texels_per_metre * (s * a + c * b) + m.uv_offset.y();
  return Eigen::Vector2f(static_cast<float>(u), static_cast<float>(v));
}

void PushTriangle(const Eigen::Vector3d (&p)[3], const Eigen::Vector2f (&uv)[3], int surface,
                  Mesh* mesh) {
  Triangle t;
  for (int k = 0; k < 3; ++k) t.p[k] = p[k], t.uv[k] = uv[k];
  t.surface = surface;
  mesh->triangles.push_back(t);
}

}  // namespace

void Mesh::Append(const Mesh& other) {
  const int base = static_cast<int>(surfaces.size());
  surfaces.insert(surfaces.end(), other.surfaces.begin(), other.surfaces.end());
  for (Triangle t : other.triangles) {
    t.surface += base;
    triangles.push_back(t);
  }
}

Mesh Mesh::Transformed(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) const {
  Mesh out = *this;
  for (Triangle& tri : out.triangles)
    for (auto& p : tri.p) p = R * p + t;
  return out;
}

Material RandomMaterial(Rng& rng, int bank_count, int texture_size, double metres_per_tile_lo,
                        double metres_per_tile_hi, int object) {
  Material m;
  m.surface.texture = rng.Int(0, bank_count - 1);
  const double brightness = rng.Uniform(0.75, 1.2);
  for (int k = 0; k < 3; ++k)
    m.surface.tint[k] = static_cast<float>(brightness * rng.Uniform(0.75, 1.15));
  m.surface.object = object;
  m.texels_per_metre = texture_size / rng.Uniform(metres_per_tile_lo, metres_per_tile_hi);
  m.uv_angle = rng.Uniform(0, 2 * M_PI);
  m.uv_offset = {rng.Uniform(0, texture_size), rng.Uniform(0, texture_size)};
  return m;
}

void AddQuad(const Eigen::Vector3d& origin, const Eigen::Vector3d& edge_u,
             const Eigen::Vector3d& edge_v, const Material& material, Mesh* mesh) {
  const int surface = AddSurface(material, mesh);
  const double lu = edge_u.norm(), lv = edge_v.norm();
  const Eigen::Vector3d p[4] = {origin, origin + edge_u, origin + edge_u + edge_v, origin + edge_v};
  const Eigen::Vector2f uv[4] = {PlanarUv(material, 0, 0), PlanarUv(material, lu, 0),
                                 PlanarUv(material, lu, lv), PlanarUv(material, 0, lv)};
  PushTriangle({p[0], p[1], p[2]}, {uv[0], uv[1], uv[2]}, surface, mesh);
  PushTriangle({p[0], p[2], p[3]}, {uv[0], uv[2], uv[3]}, surface, mesh);
}

void AddBox(const Eigen::Vector3d& center, const Eigen::Matrix3d& world_from_box,
            const Eigen::Vector3d& half, const std::vector<Material>& materials, Mesh* mesh) {
  // Face f: normal axis n = f / 2, sign (f % 2 ? -1 : +1); in-plane axes a, b.
  for (int f = 0; f < 6; ++f) {
    const int n = f / 2, a = (n + 1) % 3, b = (n + 2) % 3;
    const double sign = f % 2 ? -1.0 : 1.0;
    const Eigen::Vector3d axis_n = world_from_box.col(n) * half[n] * sign;
    const Eigen::Vector3d axis_a = world_from_box.col(a) * half[a];
    const Eigen::Vector3d axis_b = world_from_box.col(b) * half[b];
    const Material& m = materials.size() == 6 ? materials[f] : materials.at(0);
    AddQuad(center + axis_n - axis_a - axis_b, 2 * axis_a, 2 * axis_b, m, mesh);
  }
}

void AddCylinder(const Eigen::Vector3d& center, const Eigen::Matrix3d& world_from_cyl,
                 double radius, double height, int segments, const Material& side,
                 const Material& caps, Mesh* mesh) {
  const int side_surface = AddSurface(side, mesh);
  const int cap_surface = AddSurface(caps, mesh);
  const Eigen::Vector3d ex = world_from_cyl.col(0), ey = world_from_cyl.col(1);
  const Eigen::Vector3d axis = world_from_cyl.col(2) * (height / 2);
  auto rim = [&](int i) -> Eigen::Vector2d {
    const double a = 2 * M_PI * i / segments;
    return {radius * std::cos(a), radius * std::sin(a)};
  };
  for (int i = 0; i < segments; ++i) {
    const Eigen::Vector2d r0 = rim(i), r1 = rim(i + 1);
    const Eigen::Vector3d q0 = center + ex * r0.x() + ey * r0.y();
    const Eigen::Vector3d q1 = center + ex * r1.x() + ey * r1.y();
    const double s0 = 2 * M_PI * radius * i / segments;
    const double s1 = 2 * M_PI * radius * (i + 1) / segments;
    const Eigen::Vector2f a = PlanarUv(side, s0, 0), b = PlanarUv(side, s1, 0);
    const Eigen::Vector2f c = PlanarUv(side, s1, height), d = PlanarUv(side, s0, height);
    PushTriangle({q0 - axis, q1 - axis, q1 + axis}, {a, b, c}, side_surface, mesh);
    PushTriangle({q0 - axis, q1 + axis, q0 + axis}, {a, c, d}, side_surface, mesh);
    for (double sign : {-1.0, 1.0}) {
      const Eigen::Vector3d top = center + sign * axis;
      PushTriangle(
          {top, q0 + sign * axis, q1 + sign * axis},
          {PlanarUv(caps, 0, 0), PlanarUv(caps, r0.x(), r0.y()), PlanarUv(caps, r1.x(), r1.y())},
          cap_surface, mesh);
    }
  }
}

std::vector<Eigen::Vector3d> SampleSurfacePoints(const Mesh& mesh, int count, Rng& rng) {
  std::vector<double> cumulative;
  double total = 0;
  for (const Triangle& t : mesh.triangles) {
    total += 0.5 * (t.p[1] - t.p[0]).cross(t.p[2] - t.p[0]).norm();
    cumulative.push_back(total);
  }
  std::vector<Eigen::Vector3d> points;
  if (mesh.triangles.empty()) return points;
  for (int i = 0; i < count; ++i) {
    const double pick = rng.Uniform(0, total);
    const size_t k = std::min<size_t>(
        std::lower_bound(cumulative.begin(), cumulative.end(), pick) - cumulative.begin(),
        mesh.triangles.size() - 1);
    double a = rng.Uniform(0, 1), b = rng.Uniform(0, 1);
    if (a + b > 1) a = 1 - a, b = 1 - b;
    const Triangle& t = mesh.triangles[k];
    points.push_back(t.p[0] + a * (t.p[1] - t.p[0]) + b * (t.p[2] - t.p[0]));
  }
  return points;
}

}  // namespace srpose::synthetic
