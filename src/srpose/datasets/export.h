// The `srpose data` listing and checks: one JSON object per pair, and a verification pass
// over a split (files present, poses finite proper rotations, intrinsics sane).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "srpose/datasets/pair.h"

namespace srpose {

// {"id", "scene", "image0", "image1", "size0": [w, h], "size1", "K0": 3x3 row-major nested,
// "K1", "rotation": R_0to1 3x3, "translation": t_0to1 (3), "bbox0" (when present)} on one
// line, without a trailing newline.
std::string PairJsonLine(const PairSample& sample);

struct DatasetCheck {
  size_t pairs = 0;                               // pairs checked
  std::map<std::string, size_t> pairs_per_scene;  // good pairs per scene
  std::vector<std::string> problems;              // one line per bad pair: file and reason
};

// Checks the first `limit` pairs (all when limit == 0); never throws for a bad pair.
DatasetCheck CheckDataset(const PairDataset& dataset, size_t limit);

}  // namespace srpose
