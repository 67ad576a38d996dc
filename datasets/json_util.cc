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

namespace {
// A short description of a value for messages: scalars as written, containers by type
// (dumping a hostile, deeply nested value would recurse without bound).
std::string Short(const nlohmann::json& j) {
  if (j.is_structured()) return std::string("a JSON ") + j.type_name();
  const std::string text = j.dump();
  return text.size() > 80 ? text.substr(0, 80) + "..." : text;
}

// Numbers of nested lists, at most kMaxDepth deep (the index files nest 3 at most).
constexpr int kMaxDepth = 8;
void Flatten(const nlohmann::json& j, const std::string& what, int depth,
             std::vector<double>* out) {
  if (j.is_array()) {
    SRPOSE_CHECK(depth < kMaxDepth, what, ": lists nested deeper than ", kMaxDepth);
    for (const auto& item : j) Flatten(item, what, depth + 1, out);
    return;
  }
  out->push_back(JsonNumber(j, what));
}
}  // namespace

double JsonNumber(const nlohmann::json& j, const std::string& what) {
  SRPOSE_CHECK(j.is_number(), what, ": expected a number, got ", Short(j));
  return j.get<double>();
}

std::vector<double> JsonNumbers(const nlohmann::json& j, size_t count, const std::string& what) {
  std::vector<double> values;
  SRPOSE_CHECK(j.is_array(), what, ": expected a list of ", count, " numbers, got ", Short(j));
  Flatten(j, what, 0, &values);
  SRPOSE_CHECK(values.size() == count, what, ": expected ", count, " numbers, got ", values.size());
  return values;
}

std::string JsonString(const nlohmann::json& j, const std::string& what) {
  SRPOSE_CHECK(j.is_string(), what, ": expected a string, got ", Short(j));
  return j.get<std::string>();
}

}  // namespace srpose::data
