// Small JSON helpers for the loaders: parse a file, read typed fields with the file and
// the field path in every message.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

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

}  // namespace srpose::data
