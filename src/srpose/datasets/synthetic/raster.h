// A small CPU rasteriser: z-buffered triangles, perspective-correct trilinear texturing,
// Lambertian shading from one directional light, exact per-pixel depth.
//
// Camera convention (OpenCV): X_cam = R_cam_from_world X_world + t_cam_from_world, the camera
// looks along +z with x right and y down, and pixel (u, v) ~ K X_cam with pixel centres at
// integer coordinates, so that pixel (x, y) with depth z lifts to X_cam = z K^-1 (x, y, 1).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>

#include "srpose/datasets/synthetic/mesh.h"
#include "srpose/datasets/synthetic/texture.h"

namespace srpose::synthetic {

struct PinholeCamera {
  int width = 0;
  int height = 0;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d R_cam_from_world = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t_cam_from_world = Eigen::Vector3d::Zero();

  Eigen::Vector3d Center() const { return -R_cam_from_world.transpose() * t_cam_from_world; }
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
