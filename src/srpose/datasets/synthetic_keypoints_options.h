// Options of the keypoint-level synthetic pairs (`data.keypoints`); see
// srpose/train/synthetic_keypoints.h for what they generate.
#pragma once

#include <string>

#include "srpose/core/config.h"

namespace srpose {

struct SyntheticKeypointOptions {
  int num_keypoints = 256;  // per view
  int descriptor_dim = 128;
  int num_points = 400;  // 3-D points in the cloud
  double outlier_fraction = 0.2;
  double pixel_noise = 0.5;       // standard deviation, pixels
  double descriptor_noise = 0.3;  // per-component std before renormalisation (x 1/sqrt(D))
  // Descriptor structure of real detectors (off by default: independent Gaussian
  // directions). With descriptor_clusters = C > 0 every point (and outlier) is a near copy
  // of one of C prototypes, cluster_spread its own part, as repeated texture makes SIFT
  // descriptors look alike; descriptor_offset adds a shared component to every descriptor,
  // as SIFT's non-negative ones share one (cosine of unrelated descriptors ~0.45, not 0).
  int descriptor_clusters = 0;
  double cluster_spread = 0.5;
  double descriptor_offset = 0.0;
  double max_rotation_deg = 30.0;
  double min_translation_m = 0.2;
  double max_translation_m = 1.0;
  double min_depth_m = 2.0;
  double max_depth_m = 6.0;
  int train_pairs = 2000;
  int val_pairs = 200;
  int test_pairs = 200;
  int64_t seed = 0;

  template <class V>
  void Visit(V& v) {
    v.Field("num_keypoints", num_keypoints, "keypoints per view");
    v.Field("descriptor_dim", descriptor_dim, "descriptor width");
    v.Field("num_points", num_points, "3-D points per scene");
    v.Field("outlier_fraction", outlier_fraction, "fraction of keypoints that are outliers");
    v.Field("pixel_noise", pixel_noise, "keypoint noise std (pixels)");
    v.Field("descriptor_noise", descriptor_noise, "descriptor noise std (relative)");
    v.Field("descriptor_clusters", descriptor_clusters, "prototypes descriptors copy (0: none)");
    v.Field("cluster_spread", cluster_spread, "a descriptor's own part beside its prototype");
    v.Field("descriptor_offset", descriptor_offset, "weight of a component shared by all");
    v.Field("max_rotation_deg", max_rotation_deg, "largest relative rotation (degrees)");
    v.Field("min_translation_m", min_translation_m, "smallest baseline (metres)");
    v.Field("max_translation_m", max_translation_m, "largest baseline (metres)");
    v.Field("min_depth_m", min_depth_m, "nearest point depth in camera 0");
    v.Field("max_depth_m", max_depth_m, "farthest point depth in camera 0");
    v.Field("train_pairs", train_pairs, "pairs in the train split");
    v.Field("val_pairs", val_pairs, "pairs in the val split");
    v.Field("test_pairs", test_pairs, "pairs in the test split");
    v.Field("seed", seed, "seed of the generator");
  }
  void Check() const;
  int PairsIn(const std::string& split) const;
};

}  // namespace srpose
