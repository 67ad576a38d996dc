// Options of the built-in synthetic renderer (config section `data.synthetic`).
//
// Every pair is a pure function of (seed, split, index): rendered on the fly by a small CPU
// rasteriser, with exact poses, intrinsics and depth. Tasks:
//   scene   rooms of textured planes, boxes and cylinders seen by two cameras with different
//           intrinsics and image sizes, both looking at a common target point;
//   object  a textured object moving in front of one fixed camera among static distractors
//           (T_0to1 = E_1 E_0^-1 with E_i = cam_from_object at view i);
//   mapfree one reference image per scene and a query sequence; view 0 of every pair of a
//           scene is the reference.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "srpose/core/config.h"

namespace srpose {

struct SyntheticOptions {
  std::string task = "scene";
  int64_t seed = 0;
  int train_pairs = 20000;
  int val_pairs = 500;
  int test_pairs = 1000;
  // Pairs that share one room / object (one subset of the per-scene sampler); for mapfree
  // the length of the query sequence of one reference image.
  int pairs_per_scene = 20;
  // Relative pose limits: angle of R_0to1 (degrees) and |camera motion| (metres) for the
  // scene and mapfree tasks; the object moves at most object_max_translation_m.
  double max_rotation_deg = 60.0;
  double max_translation_m = 2.0;
  double min_translation_m = 0.2;
  double object_max_translation_m = 0.15;
  // Camera sampling: width in pixels, aspect = width / height, focal = fx / width,
  // principal point offset from the centre as a fraction of the size.
  std::vector<double> width_range = {480, 800};
  std::vector<double> aspect_range = {4.0 / 3.0, 16.0 / 9.0};
  std::vector<double> focal_range = {0.6, 1.1};
  double principal_jitter = 0.04;
  // Scene content.
  int room_boxes = 7;
  int room_cylinders = 2;
  int object_distractors = 5;
  // Textures: a bank generated once per (seed, split), each 2^k texels wide; detail scales
  // the number of random shapes and glyphs drawn on each.
  int texture_bank = 32;
  int texture_size = 512;
  double texture_detail = 1.0;
  // Photometric: per-view gain in [1 - j, 1 + j] and additive Gaussian noise (grey levels).
  double exposure_jitter = 0.1;
  double noise_sigma = 0.0;
  // Object task: number of model points sampled on the object surface (ADD / ADD-S).
  int object_points = 1000;

  template <class V>
  void Visit(V& v) {
    v.Choice("task", task, {"scene", "object", "mapfree"}, "scene, object or mapfree pairs");
    v.Field("seed", seed, "seed of the renderer (splits use separate streams)");
    v.Field("train_pairs", train_pairs, "pairs in the train split");
    v.Field("val_pairs", val_pairs, "pairs in the val split");
    v.Field("test_pairs", test_pairs, "pairs in the test split");
    v.Field("pairs_per_scene", pairs_per_scene, "pairs per room / object / reference image");
    v.Field("max_rotation_deg", max_rotation_deg, "largest relative rotation (degrees)");
    v.Field("max_translation_m", max_translation_m, "largest camera motion (metres)");
    v.Field("min_translation_m", min_translation_m, "smallest camera motion (metres)");
    v.Field("object_max_translation_m", object_max_translation_m,
            "largest object motion, object task (metres)");
    v.Field("width_range", width_range, "image width range [min, max] (pixels)");
    v.Field("aspect_range", aspect_range, "width / height range [min, max]");
    v.Field("focal_range", focal_range, "fx / width range [min, max]");
    v.Field("principal_jitter", principal_jitter, "principal point offset / image size");
    v.Field("room_boxes", room_boxes, "boxes per room");
    v.Field("room_cylinders", room_cylinders, "cylinders per room");
    v.Field("object_distractors", object_distractors, "static distractors, object task");
    v.Field("texture_bank", texture_bank, "procedural textures per split");
    v.Field("texture_size", texture_size, "texture width in texels (power of two)");
    v.Field("texture_detail", texture_detail, "density of shapes and glyphs in textures");
    v.Field("exposure_jitter", exposure_jitter, "per-view gain jitter");
    v.Field("noise_sigma", noise_sigma, "additive Gaussian noise (grey levels)");
    v.Field("object_points", object_points, "object model points for ADD");
  }
  void Check() const;

  // Number of pairs of `split` (train, val or test).
  int PairsInSplit(const std::string& split) const;
};

}  // namespace srpose
