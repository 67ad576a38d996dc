// Options of the pair datasets (config section `data`).
//
// Paths: `root` is the dataset folder of docs/DATA.md (e.g. data/scannet). `index` is the
// training index folder (default: <root>/index, or the dataset's own default below) and
// `test_index` the folder of the official val / test assets (assets/<...>_1500 of the
// SRPose repository). Relative index paths are taken as they are (relative to the working
// directory). Every per-dataset default is the value docs/DATA.md gives.
#pragma once

#include <string>
#include <vector>

#include "srpose/core/config.h"
#include "srpose/datasets/augment.h"
#include "srpose/datasets/synthetic/options.h"
#include "srpose/datasets/synthetic_keypoints_options.h"

namespace srpose {

// ScanNet (docs/DATA.md 2): train pairs need score > min_overlap_train.
struct ScanNetOptions {
  double min_overlap_train = 0.4;
  double min_overlap_test = 0.0;  // val / test (test.npz has no score: keeps all 1500)
  int samples_per_subset = 200;

  template <class V>
  void Visit(V& v) {
    v.Field("min_overlap_train", min_overlap_train, "train: keep pairs with score > this");
    v.Field("min_overlap_test", min_overlap_test, "val / test: keep pairs with score > this");
    v.Field("samples_per_subset", samples_per_subset, "draws per scene npz and epoch");
  }
  void Check() const {
    CheckKey(samples_per_subset >= 1, "samples_per_subset", samples_per_subset, "must be >= 1");
  }
};

// MegaDepth (docs/DATA.md 3): scene infos converted by scripts/convert_megadepth_index.py.
struct MegaDepthOptions {
  double min_overlap = 0.0;  // keep pairs with overlap > this (test forces 0)
  int samples_per_subset = 200;

  template <class V>
  void Visit(V& v) {
    v.Field("min_overlap", min_overlap, "train / val: keep pairs with overlap > this");
    v.Field("samples_per_subset", samples_per_subset, "draws per scene info and epoch");
  }
  void Check() const {
    CheckKey(samples_per_subset >= 1, "samples_per_subset", samples_per_subset, "must be >= 1");
  }
};

// HO3D v3 (docs/DATA.md 5): meta converted by scripts/convert_ho3d_meta.py.
struct HO3DOptions {
  double max_angle_deg = 45.0;  // train pairs: object rotations differ by less than this
  int min_mask_pixels = 100;    // frames with fewer object pixels in seg/ are dropped
  int samples_per_subset = 4000;
  std::vector<std::string> held_out = {"BB14", "SMu1", "MC1", "GSF14", "SM2", "SM3",
                                       "SM4",  "SM5",  "MC2", "MC4",   "MC5", "MC6"};

  template <class V>
  void Visit(V& v) {
    v.Field("max_angle_deg", max_angle_deg, "train: max object rotation difference (deg)");
    v.Field("min_mask_pixels", min_mask_pixels, "min object pixels of a kept frame");
    v.Field("samples_per_subset", samples_per_subset, "draws per sequence and epoch");
    v.Field("held_out", held_out, "train sequences left out of training");
  }
  void Check() const {
    CheckKey(max_angle_deg > 0 && max_angle_deg <= 180, "max_angle_deg", max_angle_deg,
             "must be in (0, 180]");
    CheckKey(min_mask_pixels >= 1, "min_mask_pixels", min_mask_pixels, "must be >= 1");
    CheckKey(samples_per_subset >= 1, "samples_per_subset", samples_per_subset, "must be >= 1");
  }
};

// Linemod / BOP lm (docs/DATA.md 6).
struct LinemodOptions {
  double max_angle_deg = 45.0;
  double min_visible_fraction = 0.75;
  int samples_per_subset = 200;
  int num_objects = 15;  // object ids 1..num_objects
  int num_scenes = 50;   // train_pbr scenes 0..num_scenes-1 (missing folders are skipped)

  template <class V>
  void Visit(V& v) {
    v.Field("max_angle_deg", max_angle_deg, "train: max rotation angle of a pair (deg)");
    v.Field("min_visible_fraction", min_visible_fraction, "min visib_fract of a kept frame");
    v.Field("samples_per_subset", samples_per_subset, "draws per (object, scene) and epoch");
    v.Field("num_objects", num_objects, "object ids 1..N");
    v.Field("num_scenes", num_scenes, "PBR scenes 0..N-1");
  }
  void Check() const {
    CheckKey(max_angle_deg > 0 && max_angle_deg <= 180, "max_angle_deg", max_angle_deg,
             "must be in (0, 180]");
    CheckKey(min_visible_fraction >= 0 && min_visible_fraction <= 1, "min_visible_fraction",
             min_visible_fraction, "must be in [0, 1]");
    CheckKey(samples_per_subset >= 1, "samples_per_subset", samples_per_subset, "must be >= 1");
    CheckKey(num_objects >= 1, "num_objects", num_objects, "must be >= 1");
    CheckKey(num_scenes >= 1, "num_scenes", num_scenes, "must be >= 1");
  }
};

// Niantic map-free (docs/DATA.md 7).
struct MapFreeOptions {
  double min_overlap = 0.2;  // train: min_overlap < overlap < max_overlap (both strict)
  double max_overlap = 0.7;
  int samples_per_subset = 200;
  int val_stride = 5;  // val keeps every N-th query
  int width = 540;     // K is rescaled to this target size
  int height = 720;

  template <class V>
  void Visit(V& v) {
    v.Field("min_overlap", min_overlap, "train: keep overlap > this");
    v.Field("max_overlap", max_overlap, "train: keep overlap < this");
    v.Field("samples_per_subset", samples_per_subset, "draws per scene and epoch");
    v.Field("val_stride", val_stride, "val: keep every N-th query frame");
    v.Field("width", width, "target width K is rescaled to");
    v.Field("height", height, "target height K is rescaled to");
  }
  void Check() const {
    CheckKey(min_overlap >= 0 && min_overlap < max_overlap, "min_overlap", min_overlap,
             "must be in [0, max_overlap)");
    CheckKey(max_overlap <= 1, "max_overlap", max_overlap, "must be <= 1");
    CheckKey(samples_per_subset >= 1, "samples_per_subset", samples_per_subset, "must be >= 1");
    CheckKey(val_stride >= 1, "val_stride", val_stride, "must be >= 1");
    CheckKey(width >= 1, "width", width, "must be >= 1");
    CheckKey(height >= 1, "height", height, "must be >= 1");
  }
};

// Custom data: a COLMAP sparse model (text or binary) and its image folder. Pairs share 3D
// points: overlap = shared / min(points_i, points_j) must lie in [min_overlap, max_overlap].
// Split: pair k (in (i, j) order) is val when k % val_every == 0, train otherwise; test
// takes every pair.
struct ColmapOptions {
  std::string images = "images";  // image folder, relative to data.root unless absolute
  std::string model;              // sparse model folder; default: data.index or <root>/sparse/0
  double min_overlap = 0.1;
  double max_overlap = 0.9;
  int min_shared_points = 10;
  int val_every = 10;
  int samples_per_subset = 0;  // 0 = plain shuffle of all pairs

  template <class V>
  void Visit(V& v) {
    v.Field("images", images, "image folder (relative to data.root)");
    v.Field("model", model, "sparse model folder (cameras/images/points3D .txt or .bin)");
    v.Field("min_overlap", min_overlap, "min shared / min(points_i, points_j)");
    v.Field("max_overlap", max_overlap, "max shared / min(points_i, points_j)");
    v.Field("min_shared_points", min_shared_points, "min shared 3D points of a pair");
    v.Field("val_every", val_every, "every N-th pair is val, the others train");
    v.Field("samples_per_subset", samples_per_subset, "draws per epoch (0 = all, shuffled)");
  }
  void Check() const {
    CheckKey(min_overlap >= 0 && min_overlap <= max_overlap, "min_overlap", min_overlap,
             "must be in [0, max_overlap]");
    CheckKey(max_overlap <= 1, "max_overlap", max_overlap, "must be <= 1");
    CheckKey(min_shared_points >= 1, "min_shared_points", min_shared_points, "must be >= 1");
    CheckKey(val_every >= 2, "val_every", val_every, "must be >= 2");
    CheckKey(samples_per_subset >= 0, "samples_per_subset", samples_per_subset, "must be >= 0");
  }
};

// The registered datasets' names (datasets/registry.h).
std::vector<std::string> DatasetChoices();

struct DataOptions {
  std::string name = "synthetic";  // one of datasets/registry.h's table
  std::string root;                // dataset folder
  std::string index;               // index folder or file (dataset specific)
  std::string test_index;          // official val / test assets folder (dataset specific)
  bool augment = true;             // train split, Matterport and map-free only (docs/DATA.md 1.5)
  ScanNetOptions scannet;
  MegaDepthOptions megadepth;
  HO3DOptions ho3d;
  LinemodOptions linemod;
  MapFreeOptions mapfree;
  ColmapOptions colmap;
  SyntheticOptions synthetic;
  SyntheticKeypointOptions keypoints;  // data.name: synthetic_keypoints (features, no images)
  AugmentOptions augmentation;

  template <class V>
  void Visit(V& v) {
    v.Choice("name", name, DatasetChoices(), "dataset loader");
    v.Field("root", root, "dataset folder");
    v.Field("index", index, "index folder or file");
    v.Field("test_index", test_index, "folder of the official val / test pairs");
    v.Field("augment", augment, "photometric augmentation in training (Matterport, map-free)");
    v.Section("scannet", scannet, "ScanNet options");
    v.Section("megadepth", megadepth, "MegaDepth options");
    v.Section("ho3d", ho3d, "HO3D options");
    v.Section("linemod", linemod, "Linemod options");
    v.Section("mapfree", mapfree, "map-free options");
    v.Section("colmap", colmap, "COLMAP custom data options");
    v.Section("synthetic", synthetic, "the built-in synthetic renderer");
    v.Section("keypoints", keypoints, "keypoint-level synthetic pairs");
    v.Section("augmentation", augmentation, "training augmentation probabilities");
  }
  void Check() const {}
  // Whether the pairs come with images to detect on (datasets/registry.h PairContent): not
  // keypoint-level synthetic pairs, not precomputed feature pairs (data.name features).
  bool HasImages() const;
};

}  // namespace srpose
