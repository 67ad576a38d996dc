#include "srpose/datasets/json_util.h"

#include "srpose/core/file_io.h"
#include "srpose/datasets/common.h"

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

PairSample ParseObjectTestPair(const nlohmann::json& r, const std::string& root, int width,
                               int height, const std::string& what) {
  PairSample s;
  const auto& names = JsonAt(r, "pair_names", what);
  SRPOSE_CHECK(names.is_array() && names.size() == 2, what, ".pair_names: expected 2 paths");
  const auto K = JsonNumbers(JsonAt(r, "intrinsics", what), 18, what + ".intrinsics");
  const auto box = JsonNumbers(JsonAt(r, "bboxes", what), 8, what + ".bboxes");
  PairView* views[2] = {&s.view0, &s.view1};
  for (int v = 0; v < 2; ++v) {
    views[v]->name = JsonString(names[v], what + ".pair_names");
    views[v]->image_path = JoinPath(root, views[v]->name);
    views[v]->camera.width = width;
    views[v]->camera.height = height;
    views[v]->camera.K = Matrix3FromRowMajor(&K[9 * v]);
    geometry::CheckIntrinsics(views[v]->camera.K, what + ".intrinsics");
  }
  s.T_0to1.R =
      Matrix3FromRowMajor(JsonNumbers(JsonAt(r, "rotation", what), 9, what + ".rotation").data());
  const auto t = JsonNumbers(JsonAt(r, "translation", what), 3, what + ".translation");
  s.T_0to1.t = Eigen::Vector3d(t[0], t[1], t[2]);
  geometry::CheckPose(s.T_0to1, what);
  s.bbox0 = Eigen::Vector4d(box[0], box[1], box[2], box[3]);
  return s;
}

}  // namespace srpose::data
