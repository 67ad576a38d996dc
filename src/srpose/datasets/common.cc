#include "srpose/datasets/common.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "srpose/core/file_io.h"
#include "srpose/core/npz.h"

namespace srpose::data {

namespace fs = std::filesystem;

std::string JoinPath(const std::string& a, const std::string& b) {
  if (a.empty() || (!b.empty() && b[0] == '/')) return b;
  return (fs::path(a) / b).string();
}

bool FileExists(const std::string& path) {
  std::error_code ec;
  return fs::is_regular_file(path, ec);
}

bool DirExists(const std::string& path) {
  std::error_code ec;
  return fs::is_directory(path, ec);
}

void RequireFile(const std::string& path, const std::string& what) {
  SRPOSE_CHECK(FileExists(path), what, " not found: ", path);
}

void RequireDir(const std::string& path, const std::string& what) {
  SRPOSE_CHECK(DirExists(path), what, " folder not found: ", path);
}

std::vector<std::string> ListDirs(const std::string& dir) {
  RequireDir(dir, "dataset");
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_directory()) names.push_back(entry.path().filename().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

std::vector<std::string> ListFiles(const std::string& dir, const std::string& suffix) {
  RequireDir(dir, "dataset");
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (!entry.is_regular_file() || name.size() < suffix.size()) continue;
    if (name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0) {
      names.push_back(name);
    }
  }
  std::sort(names.begin(), names.end());
  return names;
}

std::string Or(const std::string& value, const std::string& fallback) {
  return value.empty() ? fallback : value;
}

std::vector<std::string> ReadLines(const std::string& path) {
  std::istringstream in(ReadFile(path));
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(line);
  }
  return lines;
}

std::vector<std::string> SplitWhitespace(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> tokens;
  std::string token;
  while (in >> token) tokens.push_back(token);
  return tokens;
}

double ParseDouble(const std::string& token, const std::string& source) {
  size_t used = 0;
  double value = 0;
  try {
    value = std::stod(token, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  SRPOSE_CHECK(used == token.size() && !token.empty(), source, ": '", token, "' is not a number");
  return value;
}

int64_t ParseInteger(const std::string& token, const std::string& source) {
  const double value = ParseDouble(token, source);
  // Whole numbers of a sane size only: a cast of NaN, inf or 1e300 would be undefined.
  SRPOSE_CHECK(std::abs(value) < 1e15 && value == std::floor(value), source, ": '", token,
               "' is not an integer");
  return static_cast<int64_t>(value);
}

std::vector<double> ReadNumbers(const std::string& path, size_t count) {
  RequireFile(path, "file");
  std::vector<double> values;
  for (const auto& line : ReadLines(path)) {
    for (const auto& token : SplitWhitespace(line)) values.push_back(ParseDouble(token, path));
  }
  SRPOSE_CHECK(values.size() == count, path, ": expected ", count, " numbers, found ",
               values.size());
  return values;
}

std::vector<std::string> ReadListFile(const std::string& path) {
  RequireFile(path, "list file");
  std::vector<std::string> names;
  for (const auto& line : ReadLines(path)) {
    const auto tokens = SplitWhitespace(line);
    if (!tokens.empty()) names.push_back(tokens[0]);
  }
  return names;
}

namespace {

template <class Out>
std::vector<Out> NpyValues(const NpyArray& a, const std::string& name) {
  const int64_t n = a.numel();
  std::vector<Out> out(static_cast<size_t>(n));
  const uint8_t* p = a.data.data();
  for (int64_t i = 0; i < n; ++i) {
    switch (a.type) {
#define SRPOSE_NPY_CASE(TYPE, CTYPE)                  \
  case NpyType::TYPE: {                               \
    CTYPE v;                                          \
    std::memcpy(&v, p + i * sizeof(CTYPE), sizeof v); \
    out[i] = static_cast<Out>(v);                     \
    break;                                            \
  }
      SRPOSE_NPY_CASE(kBool, uint8_t)
      SRPOSE_NPY_CASE(kInt8, int8_t)
      SRPOSE_NPY_CASE(kInt16, int16_t)
      SRPOSE_NPY_CASE(kInt32, int32_t)
      SRPOSE_NPY_CASE(kInt64, int64_t)
      SRPOSE_NPY_CASE(kUInt8, uint8_t)
      SRPOSE_NPY_CASE(kUInt16, uint16_t)
      SRPOSE_NPY_CASE(kUInt32, uint32_t)
      SRPOSE_NPY_CASE(kUInt64, uint64_t)
      SRPOSE_NPY_CASE(kFloat32, float)
      SRPOSE_NPY_CASE(kFloat64, double)
#undef SRPOSE_NPY_CASE
    }
  }
  return out;
}

}  // namespace

std::vector<double> NpyDoubles(const NpyArray& array, const std::string& name) {
  return NpyValues<double>(array, name);
}

std::vector<int64_t> NpyInts(const NpyArray& array, const std::string& name) {
  SRPOSE_CHECK(array.type != NpyType::kFloat32 && array.type != NpyType::kFloat64, name,
               ": expected an integer array, got ", TypeName(array.type));
  return NpyValues<int64_t>(array, name);
}

void CheckShape(const NpyArray& array, const std::vector<int64_t>& shape, const std::string& name) {
  bool ok = array.shape.size() == shape.size();
  for (size_t i = 0; ok && i < shape.size(); ++i) {
    ok = shape[i] < 0 || shape[i] == array.shape[i];
  }
  std::string want = "[";
  for (size_t i = 0; i < shape.size(); ++i) {
    want += (i ? ", " : "") + (shape[i] < 0 ? std::string("N") : std::to_string(shape[i]));
  }
  SRPOSE_CHECK(ok, name, ": expected shape ", want, "], got ", array.ShapeString());
}

bool LooksLikePickle(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char first = 0;
  return in.get(first) && static_cast<unsigned char>(first) == 0x80;
}

Eigen::Matrix3d Matrix3FromRowMajor(const double* v) {
  Eigen::Matrix3d m;
  m << v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8];
  return m;
}

namespace {

int BigEndian(const unsigned char* p, int bytes) {
  int v = 0;
  for (int i = 0; i < bytes; ++i) v = (v << 8) | p[i];
  return v;
}

bool PngSize(const std::string& h, std::pair<int, int>* size) {
  const auto* p = reinterpret_cast<const unsigned char*>(h.data());
  if (h.size() < 24 || std::memcmp(p, "\x89PNG\r\n\x1a\n", 8) != 0) return false;
  *size = {BigEndian(p + 16, 4), BigEndian(p + 20, 4)};
  return true;
}

// Walks the JPEG markers up to the first start-of-frame (SOF0..SOF15 except DHT, JPG, DAC).
bool JpegSize(const std::string& h, std::pair<int, int>* size) {
  const auto* p = reinterpret_cast<const unsigned char*>(h.data());
  if (h.size() < 4 || p[0] != 0xFF || p[1] != 0xD8) return false;
  size_t i = 2;
  while (i + 9 < h.size()) {
    if (p[i] != 0xFF) return false;
    const int marker = p[i + 1];
    if (marker == 0xFF) {
      ++i;
      continue;
    }
    const int length = BigEndian(p + i + 2, 2);
    if (marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC) {
      *size = {BigEndian(p + i + 7, 2), BigEndian(p + i + 5, 2)};
      return true;
    }
    i += 2 + length;
  }
  return false;
}

}  // namespace

std::pair<int, int> ImageSize(const std::string& path) {
  RequireFile(path, "image");
  std::pair<int, int> size{0, 0};
  std::ifstream in(path, std::ios::binary);
  std::string head(65536, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<size_t>(in.gcount()));
  if (!PngSize(head, &size) && !JpegSize(head, &size)) {
    const cv::Mat image = cv::imread(path, cv::IMREAD_UNCHANGED);
    SRPOSE_CHECK(!image.empty(), path, ": not a readable image");
    size = {image.cols, image.rows};
  }
  SRPOSE_CHECK(size.first > 0 && size.second > 0, path, ": image header gives size ", size.first,
               "x", size.second);
  return size;
}

VectorDataset::VectorDataset(std::vector<PairSample> samples,
                             std::vector<std::pair<size_t, size_t>> subsets, int samples_per_subset)
    : samples_(std::move(samples)),
      subsets_(std::move(subsets)),
      samples_per_subset_(samples_per_subset) {
  if (subsets_.empty()) subsets_ = {{0, samples_.size()}};
}

PairSample VectorDataset::Get(size_t index) const {
  SRPOSE_CHECK(index < samples_.size(), "pair index ", index, " out of range (", samples_.size(),
               " pairs)");
  return samples_[index];
}

void CheckNotEmpty(size_t size, const std::string& what, const std::string& split) {
  SRPOSE_CHECK(size > 0, what, ": no pairs in split '", split, "'");
}

void CheckSplit(const std::string& split) {
  SRPOSE_CHECK(split == "train" || split == "val" || split == "test", "unknown split '", split,
               "' (expected train, val or test)");
}

}  // namespace srpose::data
