#include "srpose/datasets/synthetic/scene.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "srpose/core/error.h"
#include "srpose/geometry/pose.h"
#include "srpose/geometry/rotation.h"

namespace srpose::synthetic {

Eigen::Matrix3d Yaw(double angle) {
  return Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

namespace {

constexpr int kCylinderSegments = 24;

// Slab test of the segment a + s (b - a), s in [0, 1], against an oriented box.
bool SegmentHitsBox(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Obstacle& box) {
  const Eigen::Vector3d p = box.world_from_box.transpose() * (a - box.center);
  const Eigen::Vector3d d = box.world_from_box.transpose() * (b - a);
  double lo = 0, hi = 1;
  for (int k = 0; k < 3; ++k) {
    if (std::fabs(d[k]) < 1e-12) {
      if (std::fabs(p[k]) > box.half[k]) return false;
      continue;
    }
    double s0 = (-box.half[k] - p[k]) / d[k], s1 = (box.half[k] - p[k]) / d[k];
    if (s0 > s1) std::swap(s0, s1);
    lo = std::max(lo, s0);
    hi = std::min(hi, s1);
    if (lo > hi) return false;
  }
  return true;
}

void AddWalls(const Eigen::Vector3d& s, const TextureBank& bank, Rng& rng, Mesh* mesh) {
  auto material = [&] { return RandomMaterial(rng, bank.count(), bank.size(), 0.6, 2.5); };
  const Eigen::Vector3d ex(s.x(), 0, 0), ey(0, s.y(), 0), ez(0, 0, s.z());
  AddQuad(Eigen::Vector3d::Zero(), ex, ey, material(), mesh);  // floor
  AddQuad(ez, ex, ey, material(), mesh);                       // ceiling
  AddQuad(Eigen::Vector3d::Zero(), ex, ez, material(), mesh);
  AddQuad(ey, ex, ez, material(), mesh);
  AddQuad(Eigen::Vector3d::Zero(), ey, ez, material(), mesh);
  AddQuad(ex, ey, ez, material(), mesh);
}

// Flat posters 1 cm in front of the walls, with denser textures.
void AddPosters(const Eigen::Vector3d& s, const TextureBank& bank, Rng& rng, Mesh* mesh) {
  const int count = rng.Int(2, 6);
  for (int i = 0; i < count; ++i) {
    const int wall = rng.Int(0, 3);
    const bool along_x = wall < 2;
    const double length = along_x ? s.x() : s.y();
    const double w = rng.Uniform(0.3, std::min(1.5, length - 0.4));
    const double h = rng.Uniform(0.3, std::min(1.2, s.z() - 0.6));
    const double a = rng.Uniform(0.2, length - w - 0.2), z = rng.Uniform(0.3, s.z() - h - 0.2);
    const double inset = (wall % 2 == 0) ? 0.01 : -0.01;
    const double plane = (wall % 2 == 0) ? 0.0 : (along_x ? s.y() : s.x());
    const Eigen::Vector3d origin =
        along_x ? Eigen::Vector3d(a, plane + inset, z) : Eigen::Vector3d(plane + inset, a, z);
    const Eigen::Vector3d edge = along_x ? Eigen::Vector3d(w, 0, 0) : Eigen::Vector3d(0, w, 0);
    AddQuad(origin, edge, Eigen::Vector3d(0, 0, h),
            RandomMaterial(rng, bank.count(), bank.size(), 0.25, 0.9), mesh);
  }
}

std::vector<Material> BoxMaterials(const TextureBank& bank, Rng& rng, double lo, double hi,
                                   int object) {
  std::vector<Material> m;
  const int count = rng.Chance(0.5) ? 1 : 6;
  for (int i = 0; i < count; ++i)
    m.push_back(RandomMaterial(rng, bank.count(), bank.size(), lo, hi, object));
  return m;
}

void AddRoomBox(const Eigen::Vector3d& s, const TextureBank& bank, Rng& rng, Room* room) {
  Obstacle box;
  box.half = {rng.Uniform(0.15, 0.7), rng.Uniform(0.15, 0.7), rng.Uniform(0.1, 0.75)};
  box.world_from_box = Yaw(rng.Uniform(0, M_PI));
  const double reach = std::hypot(box.half.x(), box.half.y());
  box.center = {rng.Uniform(reach, std::max(reach, s.x() - reach)),
                rng.Uniform(reach, std::max(reach, s.y() - reach)), box.half.z()};
  if (!room->obstacles.empty() && rng.Chance(0.25)) {  // stacked on a previous box
    const Obstacle& base = room->obstacles[rng.Int(0, room->obstacles.size() - 1)];
    box.center.head<2>() = base.center.head<2>();
    box.center.z() = base.center.z() + base.half.z() + box.half.z();
  }
  AddBox(box.center, box.world_from_box, box.half, BoxMaterials(bank, rng, 0.3, 1.5, 0),
         &room->mesh);
  room->obstacles.push_back(box);
}

void AddRoomCylinder(const Eigen::Vector3d& s, const TextureBank& bank, Rng& rng, Room* room) {
  const double r = rng.Uniform(0.08, 0.35);
  const double h = rng.Chance(0.4) ? s.z() : rng.Uniform(0.4, s.z() - 0.3);
  Obstacle hull;
  hull.half = {r, r, h / 2};
  hull.world_from_box = Yaw(rng.Uniform(0, M_PI));
  hull.center = {rng.Uniform(r + 0.1, s.x() - r - 0.1), rng.Uniform(r + 0.1, s.y() - r - 0.1),
                 h / 2};
  AddCylinder(hull.center, hull.world_from_box, r, h, kCylinderSegments,
              RandomMaterial(rng, bank.count(), bank.size(), 0.3, 1.2),
              RandomMaterial(rng, bank.count(), bank.size(), 0.3, 1.2), &room->mesh);
  room->obstacles.push_back(hull);
}

RenderStyle RandomLight(Rng& rng) {
  RenderStyle style;
  Eigen::Vector3d l = rng.UnitVector();
  l.z() = std::max(0.3, std::fabs(l.z()));
  style.light_world = l.normalized();
  style.ambient = rng.Uniform(0.4, 0.7);
  return style;
}

// A random point of the room box [lo, hi] (z range given separately).
Eigen::Vector3d PointInRoom(const Room& room, double margin, double z_lo, double z_hi, Rng& rng) {
  return {rng.Uniform(margin, room.size.x() - margin), rng.Uniform(margin, room.size.y() - margin),
          rng.Uniform(z_lo, z_hi)};
}

// Camera looking at a jittered target with a small roll.
PinholeCamera Aim(PinholeCamera camera, const Eigen::Vector3d& center,
                  const Eigen::Vector3d& target, Rng& rng) {
  camera.cam_from_world =
      geometry::LookAt(center, target + rng.InBall(0.25), rng.Uniform(-12, 12) * kDeg);
  return camera;
}

bool ViewOk(const Room& room, const Eigen::Vector3d& c, const Eigen::Vector3d& target,
            double min_distance) {
  const Eigen::Vector3d d = target - c;
  return room.IsFree(c, 0.35) && d.norm() >= min_distance && std::fabs(d.normalized().z()) < 0.85 &&
         room.LineOfSight(c, target);
}

// Reference view: a free target and a camera 1-4.5 m away that sees it.
bool SampleReference(const Room& room, Rng& rng, Eigen::Vector3d* target, Eigen::Vector3d* c0) {
  for (int attempt = 0; attempt < 100; ++attempt) {
    *target = PointInRoom(room, 0.5, 0.3, std::min(1.8, room.size.z() - 0.5), rng);
    if (!room.IsFree(*target, 0.05)) continue;
    *c0 = PointInRoom(room, 0.4, 0.9, std::min(2.0, room.size.z() - 0.4), rng);
    const double d = (*target - *c0).norm();
    if (d <= 4.5 && ViewOk(room, *c0, *target, 1.0)) return true;
  }
  return false;
}

// Second camera centre within the translation limits that also sees the target; the upper
// distance shrinks with the attempt so that small rotation limits are reachable.
bool SampleSecond(const Room& room, const SyntheticOptions& o, const Eigen::Vector3d& target,
                  const PinholeCamera& camera0, const PinholeCamera& intrinsics1, Rng& rng,
                  PinholeCamera* camera1) {
  const Eigen::Vector3d c0 = camera0.Center();
  constexpr int kAttempts = 60;
  for (int k = 0; k < kAttempts; ++k) {
    const double hi = o.min_translation_m + (o.max_translation_m - o.min_translation_m) *
                                                (1.0 - static_cast<double>(k) / kAttempts);
    const Eigen::Vector3d c1 = c0 + rng.Uniform(o.min_translation_m, hi) * rng.UnitVector();
    if (c1.z() < 0.4 || c1.z() > room.size.z() - 0.3 || !ViewOk(room, c1, target, 0.8)) continue;
    *camera1 = Aim(intrinsics1, c1, target, rng);
    const geometry::Pose T_0to1 =
        geometry::RelativePose(camera0.cam_from_world, camera1->cam_from_world);
    if (geometry::RotationAngleDeg(T_0to1.R) <= o.max_rotation_deg) return true;
  }
  return false;
}

}  // namespace

bool Room::IsFree(const Eigen::Vector3d& p, double margin) const {
  for (int k = 0; k < 3; ++k)
    if (p[k] < margin || p[k] > size[k] - margin) return false;
  for (const Obstacle& o : obstacles) {
    const Eigen::Vector3d q = o.world_from_box.transpose() * (p - o.center);
    if ((q.cwiseAbs() - o.half).maxCoeff() < margin) return false;
  }
  return true;
}

bool Room::LineOfSight(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const {
  for (const Obstacle& o : obstacles)
    if (SegmentHitsBox(a, b, o)) return false;
  return true;
}

Room MakeRoom(int boxes, int cylinders, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
              const TextureBank& bank, Rng& rng) {
  Room room;
  for (int k = 0; k < 3; ++k) room.size[k] = rng.Uniform(lo[k], hi[k]);
  room.style = RandomLight(rng);
  AddWalls(room.size, bank, rng, &room.mesh);
  AddPosters(room.size, bank, rng, &room.mesh);
  for (int i = 0; i < boxes; ++i) AddRoomBox(room.size, bank, rng, &room);
  for (int i = 0; i < cylinders; ++i) AddRoomCylinder(room.size, bank, rng, &room);
  return room;
}

PinholeCamera RandomIntrinsics(const SyntheticOptions& o, Rng& rng) {
  PinholeCamera camera;
  camera.width = static_cast<int>(std::lround(rng.Uniform(o.width_range[0], o.width_range[1])));
  const double aspect = rng.Uniform(o.aspect_range[0], o.aspect_range[1]);
  camera.height = std::max(16, static_cast<int>(std::lround(camera.width / aspect)));
  const double f = rng.Uniform(o.focal_range[0], o.focal_range[1]) * camera.width;
  camera.K << f, 0, 0, 0, f * rng.Uniform(0.99, 1.01), 0, 0, 0, 1;
  camera.K(0, 2) =
      (camera.width - 1) / 2.0 + rng.Uniform(-1, 1) * o.principal_jitter * camera.width;
  camera.K(1, 2) =
      (camera.height - 1) / 2.0 + rng.Uniform(-1, 1) * o.principal_jitter * camera.height;
  return camera;
}

void SampleScenePair(const Room& room, const SyntheticOptions& options, Rng& rng,
                     PinholeCamera* camera0, PinholeCamera* camera1) {
  for (int attempt = 0; attempt < 50; ++attempt) {
    Eigen::Vector3d target, c0;
    if (!SampleReference(room, rng, &target, &c0)) continue;
    *camera0 = Aim(RandomIntrinsics(options, rng), c0, target, rng);
    if (SampleSecond(room, options, target, *camera0, RandomIntrinsics(options, rng), rng, camera1))
      return;
  }
  SRPOSE_FAIL("synthetic scene: no camera pair satisfies max_rotation_deg=",
              options.max_rotation_deg, " and translation [", options.min_translation_m, ", ",
              options.max_translation_m, "] m in this room");
}

void SampleQuerySequence(const Room& room, const SyntheticOptions& options, int count, Rng& rng,
                         PinholeCamera* reference, std::vector<PinholeCamera>* queries) {
  for (int attempt = 0; attempt < 50; ++attempt) {
    Eigen::Vector3d target, c0;
    if (!SampleReference(room, rng, &target, &c0)) continue;
    *reference = Aim(RandomIntrinsics(options, rng), c0, target, rng);
    const PinholeCamera intrinsics = RandomIntrinsics(options, rng);
    PinholeCamera first, last;
    if (!SampleSecond(room, options, target, *reference, intrinsics, rng, &first) ||
        !SampleSecond(room, options, target, *reference, intrinsics, rng, &last))
      continue;
    const Eigen::Vector3d a = first.Center(), b = last.Center();
    const Eigen::Vector3d ja = rng.InBall(0.2), jb = rng.InBall(0.2);
    const double ra = rng.Uniform(-10, 10) * kDeg, rb = rng.Uniform(-10, 10) * kDeg;
    queries->assign(count, intrinsics);
    bool ok = true;
    for (int q = 0; q < count && ok; ++q) {
      const double s = count > 1 ? static_cast<double>(q) / (count - 1) : 0.0;
      const Eigen::Vector3d c = a + s * (b - a);
      (*queries)[q].cam_from_world =
          geometry::LookAt(c, target + ja + s * (jb - ja), ra + s * (rb - ra));
      const geometry::Pose T_0to1 =
          geometry::RelativePose(reference->cam_from_world, (*queries)[q].cam_from_world);
      ok = ViewOk(room, c, target, 0.8) &&
           geometry::RotationAngleDeg(T_0to1.R) <= options.max_rotation_deg;
    }
    if (ok) return;
  }
  SRPOSE_FAIL("synthetic mapfree: no query sequence satisfies max_rotation_deg=",
              options.max_rotation_deg, " and max_translation_m=", options.max_translation_m);
}

}  // namespace srpose::synthetic
