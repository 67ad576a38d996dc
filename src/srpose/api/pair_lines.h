// The JSON-lines pair format of `srpose infer --pairs` (as `srpose data --out` writes it):
// one pair a line in (image0, image1, K0, K1 [, bbox0, id]; other fields ignored), one pose
// a line out.
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "srpose/geometry/pose.h"
#include "srpose/srpose.h"

namespace srpose {

struct PairLine {
  size_t line = 0;      // 1-based line number
  nlohmann::json id;    // the line's "id", else its number
  PairRequest request;  // named FILE:LINE
};

// The pairs of a file, blank lines skipped; relative image paths are under `root` when it
// is given. A bad line throws naming FILE:LINE, or (skip_bad) becomes a refused output line
// in `skipped` with a warning.
struct PairLines {
  std::vector<PairLine> lines;
  std::vector<nlohmann::ordered_json> skipped;
};
PairLines ReadPairLines(const std::string& file, const std::string& root, bool skip_bad);

// {"rotation": rows, "translation": [x, y, z]}: how `srpose infer` writes a pose.
nlohmann::json PoseJson(const geometry::Pose& T_0to1);

// The output line of `pair`: line, id, valid [, reason, refused]; unless refused the image
// paths, the pose and the keypoint counts; the stage times.
nlohmann::ordered_json PoseLineJson(const PairLine& pair, const PoseResult& result);

}  // namespace srpose
