#include "srpose/api/pair_lines.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "srpose/api/public_types.h"
#include "srpose/core/error.h"

namespace srpose {
namespace {

bool AllNumbers(const nlohmann::json& a) {
  return std::all_of(a.begin(), a.end(), [](const auto& v) { return v.is_number(); });
}

// A 3x3 array of numbers, or [fx, fy, cx, cy].
cv::Matx33d ReadK(const nlohmann::json& row, const char* key) {
  SRPOSE_CHECK(row.contains(key), key, " is missing");
  const nlohmann::json& k = row[key];
  if (k.is_array() && k.size() == 4 && AllNumbers(k)) {
    return MakeK(k[0].get<double>(), k[1].get<double>(), k[2].get<double>(), k[3].get<double>());
  }
  SRPOSE_CHECK(k.is_array() && k.size() == 3, key,
               ": expected a 3x3 array of numbers or [fx, fy, cx, cy]");
  cv::Matx33d K;
  for (int r = 0; r < 3; ++r) {
    SRPOSE_CHECK(k[r].is_array() && k[r].size() == 3, key,
                 ": expected a 3x3 array of numbers or [fx, fy, cx, cy]");
    for (int c = 0; c < 3; ++c) {
      SRPOSE_CHECK(k[r][c].is_number(), key, "[", r, "][", c, "] is not a number");
      K(r, c) = k[r][c].get<double>();
    }
  }
  return K;
}

std::string ReadPath(const nlohmann::json& row, const char* key, const std::string& root) {
  SRPOSE_CHECK(row.contains(key) && row[key].is_string() && !row[key].get<std::string>().empty(),
               key, " must be a non-empty file path");
  const std::filesystem::path path = row[key].get<std::string>();
  return root.empty() || path.is_absolute() ? path.string() : (root / path).string();
}

PairLine ParsePairLine(const std::string& text, size_t line, const std::string& name,
                       const std::string& root) {
  nlohmann::json row;
  try {
    row = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception&) {
    SRPOSE_FAIL("not a JSON object");
  }
  SRPOSE_CHECK(row.is_object(), "not a JSON object");
  PairLine p;
  p.line = line;
  p.id = row.value("id", nlohmann::json(line));
  p.request.name = name;
  p.request.image0 = ReadPath(row, "image0", root);
  p.request.image1 = ReadPath(row, "image1", root);
  p.request.K0 = ReadK(row, "K0");
  p.request.K1 = ReadK(row, "K1");
  if (row.contains("bbox0") && !row["bbox0"].is_null()) {
    const nlohmann::json& b = row["bbox0"];
    SRPOSE_CHECK(b.is_array() && b.size() == 4 && AllNumbers(b),
                 "bbox0: expected [x0, y0, x1, y1]");
    p.request.box0 =
        Box{b[0].get<double>(), b[1].get<double>(), b[2].get<double>(), b[3].get<double>()};
  }
  return p;
}

}  // namespace

PairLines ReadPairLines(const std::string& file, const std::string& root, bool skip_bad) {
  std::ifstream in(file);
  SRPOSE_CHECK(in, "cannot read ", file);
  PairLines pairs;
  std::string text;
  for (size_t n = 1; std::getline(in, text); ++n) {
    if (text.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string name = file + ":" + std::to_string(n);
    try {
      pairs.lines.push_back(ParsePairLine(text, n, name, root));
    } catch (const Error& e) {
      SRPOSE_CHECK(skip_bad, name, ": ", e.what());
      const std::string reason = name + ": " + e.what();
      spdlog::warn("{} (skipped)", reason);
      pairs.skipped.push_back(
          {{"line", n}, {"valid", false}, {"reason", reason}, {"refused", true}});
    }
  }
  SRPOSE_CHECK(!pairs.lines.empty() || !pairs.skipped.empty(), file, ": no pairs");
  return pairs;
}

nlohmann::json PoseJson(const geometry::Pose& T) {
  nlohmann::json rotation = nlohmann::json::array();
  for (int i = 0; i < 3; ++i) rotation.push_back({T.R(i, 0), T.R(i, 1), T.R(i, 2)});
  return {{"rotation", rotation}, {"translation", {T.t[0], T.t[1], T.t[2]}}};
}

nlohmann::ordered_json PoseLineJson(const PairLine& p, const PoseResult& r) {
  nlohmann::ordered_json out = {{"line", p.line}, {"id", p.id}, {"valid", r.valid}};
  if (!r.valid) out["reason"] = r.reason;
  if (r.refused) out["refused"] = true;
  if (!r.refused) {
    out["image0"] = p.request.image0, out["image1"] = p.request.image1;
    const nlohmann::json pose = PoseJson(PoseOf(r));
    out["rotation"] = pose["rotation"], out["translation"] = pose["translation"];
    out["num_keypoints0"] = r.num_keypoints0, out["num_keypoints1"] = r.num_keypoints1;
    out["num_used0"] = r.num_used0;
  }
  out["decode_ms"] = r.decode_ms, out["detect_ms"] = r.detect_ms, out["regress_ms"] = r.regress_ms;
  return out;
}

}  // namespace srpose
