#include "srpose/datasets/synthetic_keypoints_options.h"

#include <cmath>

#include "srpose/core/config.h"
#include "srpose/core/error.h"

namespace srpose {

void SyntheticKeypointOptions::Check() const {
  CheckKey(num_keypoints >= 8, "num_keypoints", num_keypoints, "must be >= 8");
  CheckKey(descriptor_dim >= 2, "descriptor_dim", descriptor_dim, "must be >= 2");
  CheckKey(num_points >= 8, "num_points", num_points, "must be >= 8");
  CheckKey(descriptor_clusters >= 0, "descriptor_clusters", descriptor_clusters, "must be >= 0");
  CheckKey(std::isfinite(cluster_spread) && cluster_spread > 0, "cluster_spread", cluster_spread,
           "must be > 0");
  CheckKey(std::isfinite(descriptor_offset) && descriptor_offset >= 0, "descriptor_offset",
           descriptor_offset, "must be >= 0");
  CheckKey(outlier_fraction >= 0 && outlier_fraction < 1, "outlier_fraction", outlier_fraction,
           "must be in [0, 1)");
  CheckKey(max_rotation_deg >= 0 && max_rotation_deg <= 180, "max_rotation_deg", max_rotation_deg,
           "must be in [0, 180]");
  CheckKey(min_translation_m >= 0 && max_translation_m >= min_translation_m, "max_translation_m",
           max_translation_m, "must be >= min_translation_m >= 0");
  CheckKey(min_depth_m > 0.2 && max_depth_m > min_depth_m, "max_depth_m", max_depth_m,
           "must exceed min_depth_m > 0.2");
  CheckKey(train_pairs >= 1 && val_pairs >= 1 && test_pairs >= 1, "train_pairs", train_pairs,
           "every split needs at least one pair");
}

int SyntheticKeypointOptions::PairsIn(const std::string& split) const {
  if (split == "train") return train_pairs;
  if (split == "val") return val_pairs;
  if (split == "test") return test_pairs;
  SRPOSE_FAIL("synthetic_keypoints: unknown split '", split, "' (train, val or test)");
}

}  // namespace srpose
