#include "srpose/datasets/synthetic/options.h"

#include <cmath>

namespace srpose {
namespace {

void CheckRange(const std::vector<double>& range, const std::string& key, double lo, double hi) {
  CheckKey(range.size() == 2, key, range.size(), "must be [min, max]");
  CheckKey(range[0] >= lo && range[0] <= range[1] && range[1] <= hi, key,
           internal::Concat("[", range[0], ", ", range[1], "]"),
           internal::Concat("must satisfy ", lo, " <= min <= max <= ", hi));
}

}  // namespace

void SyntheticOptions::Check() const {
  CheckKey(task == "scene" || task == "object" || task == "mapfree", "task", task,
           "must be scene, object or mapfree");
  CheckKey(seed >= 0, "seed", seed, "must be >= 0");
  CheckKey(train_pairs >= 0, "train_pairs", train_pairs, "must be >= 0");
  CheckKey(val_pairs >= 0, "val_pairs", val_pairs, "must be >= 0");
  CheckKey(test_pairs >= 0, "test_pairs", test_pairs, "must be >= 0");
  CheckKey(pairs_per_scene >= 1, "pairs_per_scene", pairs_per_scene, "must be >= 1");
  CheckKey(max_rotation_deg > 0 && max_rotation_deg <= 120, "max_rotation_deg", max_rotation_deg,
           "must be in (0, 120]");
  CheckKey(max_translation_m > 0 && max_translation_m <= 3, "max_translation_m", max_translation_m,
           "must be in (0, 3] (the rooms are at least 4 m wide)");
  CheckKey(min_translation_m >= 0 && min_translation_m <= max_translation_m, "min_translation_m",
           min_translation_m, "must be in [0, max_translation_m]");
  CheckKey(object_max_translation_m >= 0 && object_max_translation_m <= 0.4,
           "object_max_translation_m", object_max_translation_m, "must be in [0, 0.4]");
  CheckRange(width_range, "width_range", 64, 4096);
  CheckRange(aspect_range, "aspect_range", 0.25, 4.0);
  CheckRange(focal_range, "focal_range", 0.3, 3.0);
  CheckKey(principal_jitter >= 0 && principal_jitter <= 0.2, "principal_jitter", principal_jitter,
           "must be in [0, 0.2]");
  CheckKey(room_boxes >= 0 && room_boxes <= 30, "room_boxes", room_boxes, "must be in [0, 30]");
  CheckKey(room_cylinders >= 0 && room_cylinders <= 10, "room_cylinders", room_cylinders,
           "must be in [0, 10]");
  CheckKey(object_distractors >= 0 && object_distractors <= 20, "object_distractors",
           object_distractors, "must be in [0, 20]");
  CheckKey(texture_bank >= 1 && texture_bank <= 1024, "texture_bank", texture_bank,
           "must be in [1, 1024]");
  const bool power_of_two = texture_size > 0 && (texture_size & (texture_size - 1)) == 0;
  CheckKey(power_of_two && texture_size >= 64 && texture_size <= 2048, "texture_size", texture_size,
           "must be a power of two in [64, 2048]");
  CheckKey(texture_detail > 0 && texture_detail <= 8, "texture_detail", texture_detail,
           "must be in (0, 8]");
  CheckKey(exposure_jitter >= 0 && exposure_jitter < 1, "exposure_jitter", exposure_jitter,
           "must be in [0, 1)");
  CheckKey(noise_sigma >= 0 && noise_sigma <= 50, "noise_sigma", noise_sigma, "must be in [0, 50]");
  CheckKey(object_points >= 8 && object_points <= 100000, "object_points", object_points,
           "must be in [8, 100000]");
}

int SyntheticOptions::PairsInSplit(const std::string& split) const {
  if (split == "train") return train_pairs;
  if (split == "val") return val_pairs;
  if (split == "test") return test_pairs;
  throw Error("synthetic dataset: unknown split '" + split + "' (train, val or test)");
}

}  // namespace srpose
