// Triangle meshes of the synthetic scenes: textured quads, boxes and cylinders.
//
// Points are in metres in the frame the mesh is built in (world for rooms, object frame for
// the object task). Texture coordinates are level-0 texels of the surface's bank texture.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "srpose/datasets/synthetic/random.h"

namespace srpose::synthetic {

// Appearance of one surface (a wall, a box face, a cylinder side).
struct Surface {
  int texture = 0;                                 // index in the TextureBank
  Eigen::Vector3f tint = Eigen::Vector3f::Ones();  // per-channel (B, G, R) gain
  int object = 0;                                  // 0: static background, 1: the moving object
};

struct Triangle {
  Eigen::Vector3d p[3];
  Eigen::Vector2f uv[3];
  int surface = 0;
};

struct Mesh {
  std::vector<Triangle> triangles;
  std::vector<Surface> surfaces;

  // Appends `other`, renumbering its surfaces.
  void Append(const Mesh& other);
  // A copy with every point mapped by X' = R X + t (dst_from_src).
  Mesh Transformed(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) const;
};

// Random appearance: bank texture, tint, texels per metre, uv rotation and offset.
struct Material {
  Surface surface;
  double texels_per_metre = 256;
  double uv_angle = 0;
  Eigen::Vector2d uv_offset = Eigen::Vector2d::Zero();
};
// `metres_per_tile` is the range of the physical size one texture tile covers.
Material RandomMaterial(Rng& rng, int bank_count, int texture_size, double metres_per_tile_lo,
                        double metres_per_tile_hi, int object = 0);

// Parallelogram origin + s * edge_u + t * edge_v, s, t in [0, 1]; two triangles.
void AddQuad(const Eigen::Vector3d& origin, const Eigen::Vector3d& edge_u,
             const Eigen::Vector3d& edge_v, const Material& material, Mesh* mesh);

// Box centred at `center` with axes the columns of world_from_box and half sizes `half`;
// `materials` gives one material per face (1 entry: all faces share it, 6: one each).
void AddBox(const Eigen::Vector3d& center, const Eigen::Matrix3d& world_from_box,
            const Eigen::Vector3d& half, const std::vector<Material>& materials, Mesh* mesh);

// Closed cylinder around the axis world_from_cyl.col(2) through `center`, `segments`
// side quads plus two cap fans; side and caps get their own materials.
void AddCylinder(const Eigen::Vector3d& center, const Eigen::Matrix3d& world_from_cyl,
                 double radius, double height, int segments, const Material& side,
                 const Material& caps, Mesh* mesh);

// `count` points drawn uniformly (by area) on the mesh surface, in the mesh frame.
std::vector<Eigen::Vector3d> SampleSurfacePoints(const Mesh& mesh, int count, Rng& rng);

}  // namespace srpose::synthetic
