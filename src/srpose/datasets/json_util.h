// Small JSON helpers for the loaders: parse a file, read typed fields with the file and
// the field path in every message.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "srpose/datasets/pair.h"

namespace srpose::data {

// Throws "<path>: malformed JSON (...)" on a parse error, "<path> not found" when missing.
nlohmann::json ReadJson(const std::string& path);
// `what` names the field in messages ("cached_set_test.json: data[3].rel_pose").
const nlohmann::json& JsonAt(const nlohmann::json& j, const std::string& key,
                             const std::string& what);
double JsonNumber(const nlohmann::json& j, const std::string& what);
// A flat list of exactly `count` numbers (nested lists are flattened in row-major order).
std::vector<double> JsonNumbers(const nlohmann::json& j, size_t count, const std::string& what);
std::string JsonString(const nlohmann::json& j, const std::string& what);

// One pair of the released object test sets (ho3d_test.json, linemod_test.json, docs/DATA.md
// 5.5, 6.4): pair_names (paths under `root`), intrinsics (2 x 3x3), bboxes (2 x 4; view 0's
// is the prompt), rotation and translation of T_0to1; images are width x height. K and the
// pose are checked, naming `what`; id, scene and model points are the caller's.
PairSample ParseObjectTestPair(const nlohmann::json& record, const std::string& root, int width,
                               int height, const std::string& what);

}  // namespace srpose::data
