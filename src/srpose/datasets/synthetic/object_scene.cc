// Object task scenes: a table in a room, static distractors, one fixed camera and a
// composite textured object floating above the table.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "srpose/core/error.h"
#include "srpose/datasets/synthetic/scene.h"
#include "srpose/geometry/pose.h"

namespace srpose::synthetic {
namespace {

Eigen::Matrix3d RandomRotation(Rng& rng) {
  Eigen::Quaterniond q(rng.Normal(0, 1), rng.Normal(0, 1), rng.Normal(0, 1), rng.Normal(0, 1));
  return q.normalized().toRotationMatrix();
}

Material ObjectMaterial(const TextureBank& bank, Rng& rng, int object) {
  return RandomMaterial(rng, bank.count(), bank.size(), 0.08, 0.3, object);
}

// One convex part (box or cylinder) of a composite, centred at `center` (object frame).
void AddPart(const Eigen::Vector3d& center, double scale, const TextureBank& bank, Rng& rng,
             int object, Mesh* mesh) {
  const Eigen::Matrix3d R = RandomRotation(rng);
  if (rng.Chance(0.5)) {
    const Eigen::Vector3d half(scale * rng.Uniform(0.4, 1), scale * rng.Uniform(0.4, 1),
                               scale * rng.Uniform(0.4, 1));
    std::vector<Material> m;
    for (int f = 0; f < 6; ++f) m.push_back(ObjectMaterial(bank, rng, object));
    AddBox(center, R, half, m, mesh);
  } else {
    AddCylinder(center, R, scale * rng.Uniform(0.35, 0.8), 2 * scale * rng.Uniform(0.5, 1), 24,
                ObjectMaterial(bank, rng, object), ObjectMaterial(bank, rng, object), mesh);
  }
}

// A composite of 1-3 parts in its own frame, recentred on its vertex centroid.
Mesh MakeObjectMesh(const TextureBank& bank, Rng& rng) {
  Mesh mesh;
  const double scale = rng.Uniform(0.04, 0.09);
  AddPart(Eigen::Vector3d::Zero(), scale, bank, rng, 1, &mesh);
  const int extra = rng.Int(0, 2);
  for (int i = 0; i < extra; ++i)
    AddPart(rng.UnitVector() * scale * rng.Uniform(0.8, 1.3), scale * rng.Uniform(0.4, 0.7), bank,
            rng, 1, &mesh);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Triangle& t : mesh.triangles)
    for (const auto& p : t.p) mean += p;
  mean /= 3.0 * mesh.triangles.size();
  return mesh.Transformed(Eigen::Matrix3d::Identity(), -mean);
}

std::vector<Eigen::Vector3d> Vertices(const Mesh& mesh) {
  std::vector<Eigen::Vector3d> v;
  for (const Triangle& t : mesh.triangles)
    for (const auto& p : t.p) v.push_back(p);
  return v;
}

// Box or cylinder distractor standing on the table; returns its bounding obstacle.
Obstacle AddDistractor(const Eigen::Vector3d& base, const TextureBank& bank, Rng& rng, Mesh* mesh) {
  Obstacle hull;
  hull.world_from_box = Yaw(rng.Uniform(0, M_PI));
  if (rng.Chance(0.5)) {
    hull.half = {rng.Uniform(0.03, 0.15), rng.Uniform(0.03, 0.15), rng.Uniform(0.03, 0.18)};
    hull.center = base + Eigen::Vector3d(0, 0, hull.half.z());
    std::vector<Material> m = {ObjectMaterial(bank, rng, 0)};
    AddBox(hull.center, hull.world_from_box, hull.half, m, mesh);
  } else {
    const double r = rng.Uniform(0.03, 0.12), h = rng.Uniform(0.06, 0.35);
    hull.half = {r, r, h / 2};
    hull.center = base + Eigen::Vector3d(0, 0, h / 2);
    AddCylinder(hull.center, hull.world_from_box, r, h, 24, ObjectMaterial(bank, rng, 0),
                ObjectMaterial(bank, rng, 0), mesh);
  }
  return hull;
}

// True when a sphere (center, radius) may hide the object region in the camera's view.
bool MayOcclude(const PinholeCamera& camera, const Eigen::Vector3d& center, double radius,
                const Eigen::Vector3d& anchor, double object_radius) {
  const Eigen::Vector3d c = camera.Center();
  const Eigen::Vector3d a = anchor - c, d = center - c;
  if (d.norm() - radius > a.norm()) return false;  // entirely behind the object region
  const double angle = std::acos(std::clamp(a.normalized().dot(d.normalized()), -1.0, 1.0));
  const double reach = std::asin(std::min(1.0, object_radius / a.norm())) +
                       std::asin(std::min(1.0, radius / std::max(d.norm(), radius)));
  return angle < reach;
}

void AddTable(const TextureBank& bank, Rng& rng, ObjectScene* scene) {
  Room& room = scene->room;
  Obstacle table;
  table.half = {rng.Uniform(0.5, 0.9), rng.Uniform(0.35, 0.6), 0};
  scene->table_top = rng.Uniform(0.6, 0.9);
  table.half.z() = scene->table_top / 2;
  table.world_from_box = Yaw(rng.Uniform(0, M_PI));
  table.center = {room.size.x() / 2 + rng.Uniform(-0.3, 0.3),
                  room.size.y() / 2 + rng.Uniform(-0.3, 0.3), table.half.z()};
  std::vector<Material> m = {RandomMaterial(rng, bank.count(), bank.size(), 0.3, 1.0)};
  AddBox(table.center, table.world_from_box, table.half, m, &room.mesh);
  room.obstacles.push_back(table);
  const Eigen::Vector2d offset(rng.Uniform(-0.25, 0.25), rng.Uniform(-0.15, 0.15));
  scene->anchor = table.center + table.world_from_box.leftCols<2>() * offset;
  scene->anchor.z() = scene->table_top + scene->radius + rng.Uniform(0.08, 0.25);
}

bool PlaceCamera(const SyntheticOptions& options, Rng& rng, ObjectScene* scene) {
  for (int attempt = 0; attempt < 100; ++attempt) {
    const double distance = rng.Uniform(0.25, 0.6) + 2.5 * scene->radius;
    const double elevation = rng.Uniform(10, 45) * kDeg, azimuth = rng.Uniform(0, 2 * M_PI);
    const Eigen::Vector3d dir(std::cos(elevation) * std::cos(azimuth),
                              std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
    const Eigen::Vector3d c = scene->anchor + distance * dir;
    if (!scene->room.IsFree(c, 0.15)) continue;
    scene->camera = RandomIntrinsics(options, rng);
    scene->camera.cam_from_world = geometry::LookAt(c, scene->anchor, rng.Uniform(-10, 10) * kDeg);
    return true;
  }
  return false;
}

void PlaceDistractors(const SyntheticOptions& options, const TextureBank& bank, Rng& rng,
                      ObjectScene* scene) {
  const Obstacle table = scene->room.obstacles.back();
  const double keep_out = scene->radius + options.object_max_translation_m;
  for (int i = 0; i < options.object_distractors; ++i) {
    for (int attempt = 0; attempt < 30; ++attempt) {
      const Eigen::Vector2d local(rng.Uniform(-0.9, 0.9) * table.half.x(),
                                  rng.Uniform(-0.9, 0.9) * table.half.y());
      Eigen::Vector3d base = table.center + table.world_from_box.leftCols<2>() * local;
      base.z() = scene->table_top;
      Mesh mesh;
      const Obstacle hull = AddDistractor(base, bank, rng, &mesh);
      const double r = hull.half.norm();
      const double gap = (hull.center - scene->anchor).norm() - r - keep_out;
      if (gap < 0.03 || MayOcclude(scene->camera, hull.center, r, scene->anchor, keep_out))
        continue;
      scene->room.mesh.Append(mesh);
      break;
    }
  }
}

}  // namespace

ObjectScene MakeObjectScene(const SyntheticOptions& options, const TextureBank& bank, Rng& rng) {
  for (int attempt = 0; attempt < 20; ++attempt) {
    ObjectScene scene;
    scene.room = MakeRoom(0, 0, {3, 3, 2.5}, {5, 5, 3}, bank, rng);
    scene.object = MakeObjectMesh(bank, rng);
    scene.hull_points = Vertices(scene.object);
    for (const auto& p : scene.hull_points) scene.radius = std::max(scene.radius, p.norm());
    scene.model_points = SampleSurfacePoints(scene.object, options.object_points, rng);
    AddTable(bank, rng, &scene);
    if (!PlaceCamera(options, rng, &scene)) continue;
    PlaceDistractors(options, bank, rng, &scene);
    return scene;
  }
  SRPOSE_FAIL("synthetic object: could not place the camera in 20 rooms");
}

namespace {

// Every hull point projects inside the image (4 px margin) in front of the camera, and the
// object stays above the table.
bool PoseOk(const ObjectScene& scene, const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  const PinholeCamera& cam = scene.camera;
  for (const auto& p : scene.hull_points) {
    const Eigen::Vector3d w = R * p + t;
    if (w.z() < scene.table_top + 0.01) return false;
    const Eigen::Vector3d x = cam.cam_from_world(w);
    if (x.z() < 0.1) return false;
    const Eigen::Vector3d uv = cam.K * (x / x.z());
    if (uv.x() < 4 || uv.y() < 4 || uv.x() > cam.width - 5 || uv.y() > cam.height - 5) return false;
  }
  return true;
}

}  // namespace

ObjectMotion SampleObjectMotion(const ObjectScene& scene, const SyntheticOptions& options,
                                Rng& rng) {
  const Eigen::Matrix3d& R_cw = scene.camera.cam_from_world.R;
  for (int attempt = 0; attempt < 200; ++attempt) {
    ObjectMotion m;
    m.R_world_from_object[0] = RandomRotation(rng);
    m.t_world_from_object[0] = scene.anchor + rng.InBall(0.03);
    // Rotation about the object centre, expressed in the camera frame: R_0to1 = R_delta.
    const double angle = rng.Uniform(0, options.max_rotation_deg) * kDeg;
    const Eigen::Matrix3d R_delta = Eigen::AngleAxisd(angle, rng.UnitVector()).toRotationMatrix();
    m.R_world_from_object[1] = R_cw.transpose() * R_delta * R_cw * m.R_world_from_object[0];
    const double shrink = 1.0 - attempt / 200.0;  // smaller motions if large ones leave the view
    m.t_world_from_object[1] =
        m.t_world_from_object[0] + rng.InBall(shrink * options.object_max_translation_m);
    if (PoseOk(scene, m.R_world_from_object[0], m.t_world_from_object[0]) &&
        PoseOk(scene, m.R_world_from_object[1], m.t_world_from_object[1]))
      return m;
  }
  SRPOSE_FAIL("synthetic object: no object motion keeps the object in view (focal_range ",
              options.focal_range[0], "-", options.focal_range[1], ")");
}

}  // namespace srpose::synthetic
