// Random synthetic scenes and camera / object poses (all drawn from seeded Rng streams).
//
// World frame: metres, z up; a room spans [0, size.x] x [0, size.y] x [0, size.z].
// Poses: PinholeCamera holds cam_from_world; object poses are world_from_object (R, t).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <vector>

#include "srpose/datasets/synthetic/mesh.h"
#include "srpose/datasets/synthetic/options.h"
#include "srpose/datasets/synthetic/raster.h"
#include "srpose/datasets/synthetic/texture.h"

namespace srpose::synthetic {

inline constexpr double kDeg = M_PI / 180.0;

// The rotation by angle (radians) about the world's up axis, z.
Eigen::Matrix3d Yaw(double angle);

// Solid oriented box (boxes, cylinder hulls, tables) used for free-space and visibility tests.
struct Obstacle {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Matrix3d world_from_box = Eigen::Matrix3d::Identity();
  Eigen::Vector3d half = Eigen::Vector3d::Zero();
};

struct Room {
  Mesh mesh;
  std::vector<Obstacle> obstacles;
  Eigen::Vector3d size = Eigen::Vector3d::Zero();
  RenderStyle style;  // light and ambient of the room (gain and noise are set per view)

  // Inside the room and farther than `margin` from every obstacle.
  bool IsFree(const Eigen::Vector3d& p, double margin) const;
  // The segment a-b crosses no obstacle.
  bool LineOfSight(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const;
};

// Walls, floor, ceiling, posters, `boxes` boxes and `cylinders` cylinders; the room size is
// drawn from [lo, hi] per axis.
Room MakeRoom(int boxes, int cylinders, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
              const TextureBank& bank, Rng& rng);

// Width, height and K drawn from the option ranges (extrinsics left at identity).
PinholeCamera RandomIntrinsics(const SyntheticOptions& options, Rng& rng);

// Scene task: two cameras in `room` looking at a common target, |c1 - c0| within the
// translation limits and angle(R_0to1) <= max_rotation_deg. Throws if none is found.
void SampleScenePair(const Room& room, const SyntheticOptions& options, Rng& rng,
                     PinholeCamera* camera0, PinholeCamera* camera1);

// Map-free task: a reference camera and `count` query cameras along a smooth path; every
// query satisfies the limits relative to the reference. Queries share their intrinsics.
void SampleQuerySequence(const Room& room, const SyntheticOptions& options, int count, Rng& rng,
                         PinholeCamera* reference, std::vector<PinholeCamera>* queries);

// Object task: a room with a table and distractors, one fixed camera, an object mesh in its
// own frame, its model points and the point it floats around.
struct ObjectScene {
  Room room;
  PinholeCamera camera;
  Mesh object;                                       // object frame, Surface::object = 1
  std::vector<Eigen::Vector3d> model_points;         // object frame (metres)
  std::vector<Eigen::Vector3d> hull_points;          // mesh vertices, object frame
  Eigen::Vector3d anchor = Eigen::Vector3d::Zero();  // world
  double radius = 0;                                 // max |vertex| (metres)
  double table_top = 0;                              // world z of the table surface
};
ObjectScene MakeObjectScene(const SyntheticOptions& options, const TextureBank& bank, Rng& rng);

struct ObjectMotion {
  Eigen::Matrix3d R_world_from_object[2];
  Eigen::Vector3d t_world_from_object[2];
};
// Object poses at views 0 and 1: angle of the motion <= max_rotation_deg, displacement <=
// object_max_translation_m, the whole object inside the image and above the table in both.
ObjectMotion SampleObjectMotion(const ObjectScene& scene, const SyntheticOptions& options,
                                Rng& rng);

}  // namespace srpose::synthetic
