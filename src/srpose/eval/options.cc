#include "srpose/eval/options.h"

#include <sstream>

#include "srpose/eval/results.h"

namespace srpose {

std::vector<std::string> EvalOptions::MethodList() const {
  std::vector<std::string> list;
  std::stringstream in(methods);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (!item.empty()) list.push_back(item);
  }
  return list;
}

void EvalOptions::Check() const {
  const auto list = MethodList();
  CheckKey(!list.empty(), "methods", methods, "must name at least one method");
  for (const auto& m : list) {
    CheckKey(m == "srpose" || m == "sift-ransac" || m == "superpoint-mnn-ransac", "methods", m,
             "must be srpose, sift-ransac or superpoint-mnn-ransac");
  }
  CheckKey(split == "train" || split == "val" || split == "test", "split", split,
           "must be train, val or test");
  CheckKey(limit >= 0, "limit", limit, "must be >= 0");
  CheckKey(error_path.empty() || error_path == "a" || error_path == "b", "error_path", error_path,
           "must be '', 'a' or 'b'");
  CheckKey(max_keypoints >= 0 && max_keypoints <= 65536, "max_keypoints", max_keypoints,
           "must be in [0, 65536]");
  CheckKey(qualitative >= 0, "qualitative", qualitative, "must be >= 0");
  CheckKey(warmup >= 0, "warmup", warmup, "must be >= 0");
  CheckKey(ransac_pixel_threshold > 0, "ransac_pixel_threshold", ransac_pixel_threshold,
           "must be > 0");
  CheckKey(ransac_confidence > 0 && ransac_confidence < 1, "ransac_confidence", ransac_confidence,
           "must be in (0, 1)");
  CheckKey(ransac_max_iterations >= 1, "ransac_max_iterations", ransac_max_iterations,
           "must be >= 1");
  CheckKey(sift_ratio >= 0 && sift_ratio <= 1, "sift_ratio", sift_ratio, "must be in [0, 1]");
  CheckKey(superpoint_ratio >= 0 && superpoint_ratio <= 1, "superpoint_ratio", superpoint_ratio,
           "must be in [0, 1]");
  CheckKey(procrustes_inlier_m > 0, "procrustes_inlier_m", procrustes_inlier_m, "must be > 0");
  if (!benchmark.empty()) {
    try {
      eval::ParseBenchmark(benchmark);
    } catch (const Error& e) {
      throw ConfigError("benchmark", e.what());
    }
  }
}

}  // namespace srpose
