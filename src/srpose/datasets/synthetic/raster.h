// A small CPU rasteriser: z-buffered triangles, perspective-correct trilinear texturing,
// Lambertian shading from one directional light, exact per-pixel depth.
//
// Cameras are srpose's (geometry/camera.h: K of the image, pixel centres at integer
// coordinates; geometry/pose.h: cam_from_world maps world points into the camera, which
// looks along +z with x right and y down).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>

#include "srpose/datasets/synthetic/mesh.h"
#include "srpose/datasets/synthetic/texture.h"
#include "srpose/geometry/camera.h"
#include "srpose/geometry/pose.h"

namespace srpose::synthetic {

// A posed camera: its intrinsics and image size, and where it stands.
struct PinholeCamera : geometry::Camera {
  geometry::Pose cam_from_world;

  Eigen::Vector3d Center() const { return cam_from_world.Inverse().t; }
};

struct RenderStyle {
  Eigen::Vector3d light_world = Eigen::Vector3d(0.3, 0.2, 0.93).normalized();  // to the light
  double ambient = 0.55;   // shade = ambient + (1 - ambient) |n . light|
  double gain = 1.0;       // exposure multiplier
  double noise_sigma = 0;  // additive Gaussian noise (grey levels)
  uint64_t noise_seed = 0;
};

struct RenderedView {
  cv::Mat image;        // CV_8UC3 BGR
  cv::Mat depth;        // CV_32F camera z (metres), 0 where no surface was hit
  cv::Mat object_mask;  // CV_8U, Surface::object of the visible surface (0: background)
};

// Points closer than this to the camera plane are clipped (metres).
constexpr double kNearPlane = 0.02;

RenderedView Render(const Mesh& mesh, const PinholeCamera& camera, const TextureBank& bank,
                    const RenderStyle& style);

}  // namespace srpose::synthetic
