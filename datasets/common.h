// Helpers shared by the loaders: paths, text and numpy parsing, pose algebra and checks.
//
// Extrinsics are named for their frames: cam_from_world (world-to-camera, X_c = R X_w + t)
// and world_from_cam (camera-to-world). For two views with cam_from_world E_0, E_1 the
// relative pose is T_0to1 = E_1 E_0^-1 (cam1_from_cam0, DATASETS.md 1.2).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "datasets/pair.h"
#include "srpose/core/error.h"

namespace srpose {

struct NpyArray;

namespace data {

// A rigid transform X_b = R X_a + t.
struct Rigid {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

// Rigid from the top 3x4 of a 4x4 matrix.
Rigid RigidFromMatrix(const Eigen::Matrix4d& m);
Rigid Inverse(const Rigid& a);
// (a * b)(X) = a(b(X)).
Rigid Compose(const Rigid& a, const Rigid& b);
// T_0to1 = E_1 E_0^-1 from the two cam_from_world (or object-to-camera) transforms.
Rigid RelativePose(const Rigid& cam0_from_world, const Rigid& cam1_from_world);

// Hamilton unit quaternion (w, x, y, z) -> rotation matrix, the standard w-first formula.
// The quaternion is normalised first; the all-zero quaternion maps to the identity.
Eigen::Matrix3d QuaternionToMatrix(double w, double x, double y, double z);
// Rodrigues rotation vector (radians) -> rotation matrix.
Eigen::Matrix3d RodriguesToMatrix(const Eigen::Vector3d& rvec);
// arccos(clip((tr(R_a^T R_b) - 1) / 2, -1, 1)) in degrees.
double RotationAngleDeg(const Eigen::Matrix3d& R_a, const Eigen::Matrix3d& R_b);

// True when R is finite, orthonormal to `tol` (max |R^T R - I|) and det(R) > 0.
bool IsRotation(const Eigen::Matrix3d& R, double tol = 1e-3);
// Throws naming `source` unless R is a proper rotation and t is finite.
void CheckPose(const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const std::string& source);
// Throws naming `source` unless K is finite with fx, fy > 0 and last row (0, 0, 1).
void CheckIntrinsics(const Eigen::Matrix3d& K, const std::string& source);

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
