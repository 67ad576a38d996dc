#include "srpose/datasets/feature_pairs.h"

#include <torch/torch.h>

#include <cmath>
#include <filesystem>
#include <tuple>

#include "srpose/core/npz.h"
#include "srpose/datasets/common.h"

namespace srpose {
namespace {

namespace fs = std::filesystem;

// A floating-point member of `shape` (-1: any extent) with finite values, as float64.
torch::Tensor FloatMember(const NpzArrays& arrays, const std::string& key,
                          const std::vector<int64_t>& shape, const std::string& path) {
  const NpyArray& array = Member(arrays, key, path);
  SRPOSE_CHECK(array.type == NpyType::kFloat32 || array.type == NpyType::kFloat64, path, ": '", key,
               "' must be float32 or float64, got ", TypeName(array.type));
  data::CheckShape(array, shape, path + ": '" + key + "'");
  const auto t = ToTensor(array, path + ":" + key).to(torch::kFloat64);
  SRPOSE_CHECK(torch::isfinite(t).all().item<bool>(), path, ": '", key,
               "' contains NaN or infinite values");
  return t;
}

Eigen::MatrixXd ToEigen(const torch::Tensor& t) {
  const auto c = t.to(torch::kFloat64).contiguous().reshape({t.size(0), -1});
  Eigen::MatrixXd m(c.size(0), c.size(1));
  const double* p = c.data_ptr<double>();
  for (int64_t i = 0; i < c.size(0); ++i) {
    for (int64_t j = 0; j < c.size(1); ++j) m(i, j) = p[i * c.size(1) + j];
  }
  return m;
}

// (width, height): positive whole numbers, in any numeric dtype.
std::pair<int, int> ImageSizeMember(const NpzArrays& arrays, const std::string& key,
                                    const std::string& path) {
  const NpyArray& array = Member(arrays, key, path);
  data::CheckShape(array, {2}, path + ": '" + key + "'");
  const std::vector<double> v = data::NpyDoubles(array, path + ":" + key);
  for (double d : v) {
    SRPOSE_CHECK(std::isfinite(d) && d >= 1 && d <= 1e6 && d == std::floor(d), path, ": '", key,
                 "' must be a positive whole (width, height), got (", v[0], ", ", v[1], ")");
  }
  return {static_cast<int>(v[0]), static_cast<int>(v[1])};
}

PairView ReadView(const NpzArrays& arrays, int i, const std::string& path, int64_t* dim) {
  const std::string n = std::to_string(i);
  PairView view;
  const auto keypoints = FloatMember(arrays, "keypoints" + n, {-1, 2}, path);
  const auto descriptors = FloatMember(arrays, "descriptors" + n, {-1, -1}, path);
  SRPOSE_CHECK(descriptors.size(0) == keypoints.size(0), path, ": 'descriptors", n, "' has ",
               descriptors.size(0), " rows but 'keypoints", n, "' has ", keypoints.size(0));
  SRPOSE_CHECK(descriptors.size(1) >= 1 && (*dim < 0 || descriptors.size(1) == *dim), path,
               ": 'descriptors", n, "' are ", descriptors.size(1), "-d, 'descriptors0' ", *dim,
               "-d");
  *dim = descriptors.size(1);
  view.keypoints = keypoints.to(torch::kFloat32);
  view.descriptors = descriptors.to(torch::kFloat32);
  view.camera.K = ToEigen(FloatMember(arrays, "intrinsics" + n, {3, 3}, path));
  geometry::CheckIntrinsics(view.camera.K, path + ": 'intrinsics" + n + "'");
  std::tie(view.camera.width, view.camera.height) = ImageSizeMember(arrays, "image_size" + n, path);
  view.name = fs::path(path).stem().string() + "/" + n;
  return view;
}

geometry::Pose ReadGroundTruth(const NpzArrays& arrays, const std::string& path) {
  const Eigen::Matrix4d T = ToEigen(FloatMember(arrays, "T_0to1", {4, 4}, path));
  const Eigen::RowVector4d last = T.row(3);
  SRPOSE_CHECK((last - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() < 1e-6, path,
               ": 'T_0to1' last row must be (0, 0, 0, 1), got (", last[0], ", ", last[1], ", ",
               last[2], ", ", last[3], ")");
  const geometry::Pose pose = geometry::PoseFromMatrix(T);
  geometry::CheckPose(pose, path + ": 'T_0to1'");
  return pose;
}

Eigen::Vector4d ReadBox(const NpzArrays& arrays, const std::string& path) {
  const Eigen::Vector4d b = ToEigen(FloatMember(arrays, "bbox0", {4}, path).reshape({4, 1}));
  SRPOSE_CHECK(b[0] <= b[2] && b[1] <= b[3], path,
               ": 'bbox0' must be (x0, y0, x1, y1) with x0 <= x1 and y0 <= y1, got (", b[0], ", ",
               b[1], ", ", b[2], ", ", b[3], ")");
  return b;
}

class FeaturePairsDataset : public PairDataset {
 public:
  explicit FeaturePairsDataset(std::vector<std::string> files) : files_(std::move(files)) {}
  size_t Size() const override { return files_.size(); }
  PairSample Get(size_t index) const override {
    SRPOSE_CHECK(index < files_.size(), "pair index ", index, " out of range (", files_.size(),
                 " pairs)");
    return ReadFeaturePair(files_[index]);
  }

 private:
  std::vector<std::string> files_;
};

NpyArray Float32(const torch::Tensor& t) {
  return FromTensor(t.detach().to(torch::kCPU, torch::kFloat32).contiguous());
}

// K and the ground truth in float64: read back, they are the values the loader gave.
NpyArray Float64(const Eigen::MatrixXd& m) {
  auto t = torch::empty({m.rows(), m.cols()}, torch::kFloat64);
  for (int64_t i = 0; i < m.rows(); ++i) {
    for (int64_t j = 0; j < m.cols(); ++j) t[i][j] = m(i, j);
  }
  return FromTensor(t);
}

NpyArray Size(int width, int height) {
  return FromTensor(torch::tensor({int64_t{width}, int64_t{height}}, torch::kInt64));
}

}  // namespace

PairSample ReadFeaturePair(const std::string& path) {
  const NpzArrays arrays = ReadNpz(path);
  PairSample sample;
  sample.id = fs::path(path).stem().string();
  sample.scene = "features";
  int64_t dim = -1;
  sample.view0 = ReadView(arrays, 0, path, &dim);
  sample.view1 = ReadView(arrays, 1, path, &dim);
  sample.T_0to1 = ReadGroundTruth(arrays, path);
  if (arrays.count("bbox0")) sample.bbox0 = ReadBox(arrays, path);
  return sample;
}

void WriteFeaturePair(const std::string& path, const PairFeatures& pair) {
  NpzArrays a;
  a["keypoints0"] = Float32(pair.keypoints0);
  a["keypoints1"] = Float32(pair.keypoints1);
  a["descriptors0"] = Float32(pair.descriptors0);
  a["descriptors1"] = Float32(pair.descriptors1);
  a["intrinsics0"] = Float64(pair.camera0.K);
  a["intrinsics1"] = Float64(pair.camera1.K);
  a["image_size0"] = Size(pair.camera0.width, pair.camera0.height);
  a["image_size1"] = Size(pair.camera1.width, pair.camera1.height);
  a["T_0to1"] = Float64(pair.T_0to1.Matrix());
  if (pair.bbox0) {
    const Eigen::Vector4d& b = *pair.bbox0;
    a["bbox0"] = FromTensor(torch::tensor({b[0], b[1], b[2], b[3]}, torch::kFloat64));
  }
  WriteNpz(path, a);
}

std::unique_ptr<PairDataset> MakeFeaturePairsDataset(const DataOptions& options,
                                                     const std::string& split) {
  SRPOSE_CHECK(!options.root.empty(),
               "data.root: data.name features needs the folder of the "
               "pair files (<root>/{train,val,test}/*.npz)");
  const std::string dir = data::JoinPath(options.root, split);
  data::RequireDir(dir, "feature pairs folder");
  std::vector<std::string> files;
  for (const std::string& name : data::ListFiles(dir, ".npz")) {
    files.push_back(data::JoinPath(dir, name));
  }
  return std::make_unique<FeaturePairsDataset>(std::move(files));
}

}  // namespace srpose
