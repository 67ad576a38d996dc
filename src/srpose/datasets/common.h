// Helpers shared by the loaders: paths, text and numpy parsing.
//
// Extrinsics are geometry::Pose values named for their frames: cam_from_world (X_c = R X_w
// + t) and world_from_cam; for two views T_0to1 = geometry::RelativePose(cam0_from_world,
// cam1_from_world) (srpose/geometry/pose.h, docs/DATA.md 1.2).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "srpose/core/error.h"
#include "srpose/datasets/pair.h"
#include "srpose/geometry/camera.h"
#include "srpose/geometry/pose.h"
#include "srpose/geometry/rotation.h"

namespace srpose {

struct NpyArray;

namespace data {

// Poses, rotations and intrinsics checks: srpose/geometry (pose.h, rotation.h, camera.h).

// Paths.
std::string JoinPath(const std::string& a, const std::string& b);
bool FileExists(const std::string& path);
bool DirExists(const std::string& path);
// Throws "<what> not found: <path>" unless the file exists.
void RequireFile(const std::string& path, const std::string& what);
void RequireDir(const std::string& path, const std::string& what);
// Sorted names of the sub-folders / files of `dir` (throws when `dir` does not exist).
std::vector<std::string> ListDirs(const std::string& dir);
std::vector<std::string> ListFiles(const std::string& dir, const std::string& suffix);
// `value` when non-empty, else `fallback`.
std::string Or(const std::string& value, const std::string& fallback);

// Text.
std::vector<std::string> ReadLines(const std::string& path);
std::vector<std::string> SplitWhitespace(const std::string& line);
// Parses a finite-or-not double, throwing "<source>: '<token>' is not a number".
double ParseDouble(const std::string& token, const std::string& source);
// A whole number below 1e15 in magnitude (ids, sizes), else the same kind of error.
int64_t ParseInteger(const std::string& token, const std::string& source);
// All whitespace-separated numbers of a text file; throws unless there are `count` of them.
std::vector<double> ReadNumbers(const std::string& path, size_t count);
// First whitespace-separated token of every non-empty line of a list file.
std::vector<std::string> ReadListFile(const std::string& path);

// Numpy: any numeric array as float64 / int64 values (C order); `name` for messages.
std::vector<double> NpyDoubles(const NpyArray& array, const std::string& name);
std::vector<int64_t> NpyInts(const NpyArray& array, const std::string& name);
// Throws naming `name` unless array.shape == shape (-1 matches any extent).
void CheckShape(const NpyArray& array, const std::vector<int64_t>& shape, const std::string& name);
// True when the file starts like a Python pickle (protocol >= 2) rather than a zip (npz).
bool LooksLikePickle(const std::string& path);

// Row-major 3x3 from 9 numbers.
Eigen::Matrix3d Matrix3FromRowMajor(const double* v);

// (width, height) from the image header (PNG, JPEG; other formats are decoded). Throws
// naming the file when it is missing or not an image.
std::pair<int, int> ImageSize(const std::string& path);

// A dataset backed by a vector of ready samples (small splits: JSON test sets, fixtures).
class VectorDataset : public PairDataset {
 public:
  VectorDataset(std::vector<PairSample> samples, std::vector<std::pair<size_t, size_t>> subsets,
                int samples_per_subset);
  size_t Size() const override { return samples_.size(); }
  PairSample Get(size_t index) const override;
  std::vector<std::pair<size_t, size_t>> Subsets() const override { return subsets_; }
  int SamplesPerSubset() const override { return samples_per_subset_; }

 private:
  std::vector<PairSample> samples_;
  std::vector<std::pair<size_t, size_t>> subsets_;
  int samples_per_subset_;
};

// Throws "<what>: no pairs in split '<split>'" when size == 0.
void CheckNotEmpty(size_t size, const std::string& what, const std::string& split);
// Throws unless split is train, val or test.
void CheckSplit(const std::string& split);

}  // namespace data
}  // namespace srpose
