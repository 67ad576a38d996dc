#include "datasets/json_util.h"

#include "datasets/common.h"
#include "srpose/core/file_io.h"

namespace srpose::data {

nlohmann::json ReadJson(const std::string& path) {
  RequireFile(path, "JSON file");
  try {
    return nlohmann::json::parse(ReadFile(path));
  } catch (const nlohmann::json::exception& e) {
    SRPOSE_FAIL(path, ": malformed JSON (", e.what(), ")");
  }
}

const nlohmann::json& JsonAt(const nlohmann::json& j, const std::string& key,
                             const std::string& what) {
  SRPOSE_CHECK(j.is_object() && j.contains(key), what, ": missing key '", key, "'");
  return j.at(key);
}

double JsonNumber(const nlohmann::json& j, const std::string& what) {
  SRPOSE_CHECK(j.is_number(), what, ": expected a number, got ", j.dump());
  return j.get<double>();
}

namespace {
void Flatten(const nlohmann::json& j, const std::string& what, std::vector<double>* out) {
  if (j.is_array()) {
    for (const auto& item : j) Flatten(item, what, out);
    return;
  }
  out->push_back(JsonNumber(j, what));
}
}  // namespace

std::vector<double> JsonNumbers(const nlohmann::json& j, size_t count, const std::string& what) {
  std::vector<double> values;
  SRPOSE_CHECK(j.is_array(), what, ": expected a list of ", count, " numbers, got ", j.dump());
  Flatten(j, what, &values);
  SRPOSE_CHECK(values.size() == count, what, ": expected ", count, " numbers, got ", values.size());
  return values;
}

std::string JsonString(const nlohmann::json& j, const std::string& what) {
  SRPOSE_CHECK(j.is_string(), what, ": expected a string, got ", j.dump());
  return j.get<std::string>();
}

}  // namespace srpose::data
