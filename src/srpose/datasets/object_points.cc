#include "srpose/datasets/object_points.h"

#include <cmath>
#include <cstring>
#include <sstream>

#include "srpose/core/file_io.h"
#include "srpose/datasets/common.h"

namespace srpose {

PointList ReadXyzPoints(const std::string& path) {
  data::RequireFile(path, "model points");
  PointList points;
  for (const auto& line : data::ReadLines(path)) {
    const auto f = data::SplitWhitespace(line);
    if (f.empty()) continue;
    SRPOSE_CHECK(f.size() >= 3, path, ": expected 'x y z', got '", line, "'");
    points.emplace_back(data::ParseDouble(f[0], path), data::ParseDouble(f[1], path),
                        data::ParseDouble(f[2], path));
  }
  SRPOSE_CHECK(!points.empty(), path, ": no points");
  return points;
}

namespace {

struct PlyHeader {
  bool binary = false;
  int64_t vertices = 0;
  std::vector<std::pair<std::string, std::string>> properties;  // (type, name) of a vertex
  size_t body = 0;                                              // offset of the data
};

int PlyTypeSize(const std::string& type, const std::string& path) {
  static const std::map<std::string, int> sizes = {
      {"char", 1},  {"uchar", 1},   {"int8", 1},   {"uint8", 1},  {"short", 2}, {"ushort", 2},
      {"int16", 2}, {"uint16", 2},  {"int", 4},    {"uint", 4},   {"int32", 4}, {"uint32", 4},
      {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};
  const auto it = sizes.find(type);
  SRPOSE_CHECK(it != sizes.end(), path, ": unsupported PLY property type '", type, "'");
  return it->second;
}

PlyHeader ParsePlyHeader(const std::string& bytes, const std::string& path) {
  SRPOSE_CHECK(bytes.compare(0, 3, "ply") == 0, path, ": not a PLY file");
  const size_t end = bytes.find("end_header");
  SRPOSE_CHECK(end != std::string::npos, path, ": PLY header has no end_header");
  PlyHeader h;
  h.body = bytes.find('\n', end) + 1;
  std::istringstream in(bytes.substr(0, end));
  std::string line, element;
  while (std::getline(in, line)) {
    const auto f = data::SplitWhitespace(line);
    if (f.empty()) continue;
    if (f[0] == "format") {
      SRPOSE_CHECK(f.size() > 1 && (f[1] == "ascii" || f[1] == "binary_little_endian"), path,
                   ": unsupported PLY format '", line, "'");
      h.binary = f[1] != "ascii";
    } else if (f[0] == "element" && f.size() == 3) {
      element = f[1];
      if (element == "vertex") {
        const double n = data::ParseDouble(f[2], path);
        SRPOSE_CHECK(n >= 0 && n < 1e9 && n == std::floor(n), path, ": bad vertex count '", f[2],
                     "'");
        h.vertices = static_cast<int64_t>(n);
      }
    } else if (f[0] == "property" && element == "vertex") {
      SRPOSE_CHECK(f.size() == 3, path, ": unsupported vertex property '", line, "'");
      h.properties.emplace_back(f[1], f[2]);
    }
  }
  return h;
}

double ReadBinary(const char* p, const std::string& type) {
  if (type == "float" || type == "float32") {
    float v;
    std::memcpy(&v, p, 4);
    return v;
  }
  double v;
  std::memcpy(&v, p, 8);
  return v;
}

}  // namespace

PointList ReadPlyPoints(const std::string& path, double scale) {
  data::RequireFile(path, "model");
  const std::string bytes = ReadFile(path);
  const PlyHeader h = ParsePlyHeader(bytes, path);
  int xyz[3] = {-1, -1, -1};
  std::vector<int> offsets;
  int stride = 0;
  for (size_t i = 0; i < h.properties.size(); ++i) {
    offsets.push_back(stride);
    stride += PlyTypeSize(h.properties[i].first, path);
    for (int a = 0; a < 3; ++a) {
      if (h.properties[i].second == std::string(1, "xyz"[a])) xyz[a] = static_cast<int>(i);
    }
  }
  for (int a = 0; a < 3; ++a) {
    SRPOSE_CHECK(xyz[a] >= 0, path, ": PLY vertices lack property ", "xyz"[a]);
    const std::string& type = h.properties[xyz[a]].first;
    SRPOSE_CHECK(type == "float" || type == "float32" || type == "double" || type == "float64",
                 path, ": vertex coordinates must be float or double, got ", type);
  }
  PointList points;
  std::istringstream text(h.binary ? std::string() : bytes.substr(h.body));
  for (int64_t v = 0; v < h.vertices; ++v) {
    Eigen::Vector3d p;
    if (h.binary) {
      const size_t at = h.body + static_cast<size_t>(v) * stride;
      SRPOSE_CHECK(at + stride <= bytes.size(), path, ": truncated PLY vertex data");
      for (int a = 0; a < 3; ++a) {
        p[a] = ReadBinary(bytes.data() + at + offsets[xyz[a]], h.properties[xyz[a]].first);
      }
    } else {
      std::vector<double> values(h.properties.size());
      for (auto& value : values) SRPOSE_CHECK(text >> value, path, ": truncated PLY vertex data");
      for (int a = 0; a < 3; ++a) p[a] = values[xyz[a]];
    }
    points.push_back(p * scale);
  }
  SRPOSE_CHECK(!points.empty(), path, ": no vertices");
  return points;
}

const PointList& ObjectPointCache::Get(
    const std::string& path, const std::function<PointList(const std::string&)>& read) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = points_.find(path);
  if (it == points_.end()) it = points_.emplace(path, read(path)).first;
  return it->second;
}

}  // namespace srpose
