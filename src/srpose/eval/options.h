// Options of the evaluator (config section `eval`); the `srpose eval` flags override them.
#pragma once

#include <string>
#include <vector>

#include "srpose/core/config.h"

namespace srpose {

struct EvalOptions {
  // Comma-separated methods: srpose, sift-ransac, superpoint-mnn-ransac.
  std::string methods = "srpose";
  std::string split = "test";
  int limit = 0;  // evaluate the first N pairs only (0 = all)
  // Angular error path (docs/DATA.md 9.1): "" = the paper's choice per method (SRPose rows
  // "a", baselines "b"); "a" or "b" forces one path for every row.
  std::string error_path;
  // Keypoints per image at test time (MODEL.TEST_NUM_KEYPOINTS = 2048); 0 = detector's.
  int max_keypoints = 2048;
  int qualitative = 0;  // pictures of the first K pairs
  int warmup = 1;       // untimed passes over the first pair before timing
  // Baselines: RANSAC on normalised coordinates with threshold pixel_threshold / mean focal.
  double ransac_pixel_threshold = 0.5;
  double ransac_confidence = 0.99999;
  int ransac_max_iterations = 1000;
  double sift_ratio = 0.8;        // Lowe ratio on top of mutual NN for SIFT (0 = off)
  double superpoint_ratio = 0.0;  // plain mutual NN for SuperPoint
  bool depth_procrustes = true;   // object task with depth: metric pose by Procrustes
  double procrustes_inlier_m = 0.01;
  int64_t seed = 0;
  // The metrics table: "" = the dataset's own; one of results.h's names (pose-auc,
  // matterport, object, mapfree, ...) e.g. for feature pairs exported from that dataset.
  std::string benchmark;

  template <class V>
  void Visit(V& v) {
    v.Field("methods", methods, "comma-separated: srpose, sift-ransac, superpoint-mnn-ransac");
    v.Field("split", split, "train, val or test");
    v.Field("limit", limit, "first N pairs only (0 = all)");
    v.Field("error_path", error_path, "'' (per method), 'a' (float32) or 'b' (float64)");
    v.Field("max_keypoints", max_keypoints, "keypoints per image at test time (0: detector's)");
    v.Field("qualitative", qualitative, "qualitative pictures of the first K pairs");
    v.Field("warmup", warmup, "untimed passes over the first pair");
    v.Field("ransac_pixel_threshold", ransac_pixel_threshold, "RANSAC threshold (pixels)");
    v.Field("ransac_confidence", ransac_confidence, "RANSAC confidence");
    v.Field("ransac_max_iterations", ransac_max_iterations, "RANSAC iterations");
    v.Field("sift_ratio", sift_ratio, "SIFT: Lowe ratio test on top of mutual NN (0 = off)");
    v.Field("superpoint_ratio", superpoint_ratio, "SuperPoint: ratio test (0 = off)");
    v.Field("depth_procrustes", depth_procrustes, "object task with depth: Procrustes pose");
    v.Field("procrustes_inlier_m", procrustes_inlier_m, "Procrustes RANSAC inlier distance (m)");
    v.Field("seed", seed, "seed of the RANSAC samplers");
    v.Field("benchmark", benchmark,
            "metrics table ('' = the dataset's; e.g. matterport for its exported feature pairs)");
  }
  void Check() const;
  std::vector<std::string> MethodList() const;
};

}  // namespace srpose
