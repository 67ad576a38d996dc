// ScanNet with the LoFTR training index and the ScanNet-1500 test set (docs/DATA.md 2).
//
// Train: <index>/scene_data/train/<npz of the list>, list
// <index>/scene_data/train_list/scannet_all.txt, <index>/intrinsics.npz (index default
// <root>/index), images under <root>/train. Val / test: <test_index>/{test.npz,
// scannet_test.txt, intrinsics.npz} (default <root>/scannet_test_1500), images under
// <root>/test. Pose files are world_from_cam 4x4 text; T_0to1 = E_1 E_0^-1 with
// E = cam_from_world. The index K describes the 640x480 frame every image is resized to;
// it is rescaled by (W / 640, H / 480) to the stored image size, which keeps keypoints
// detected on a 640x480 copy and scaled back consistent with the official pipeline.
#include <Eigen/LU>
#include <cstdio>

#include "srpose/core/npz.h"
#include "srpose/datasets/common.h"
#include "srpose/datasets/loaders.h"

namespace srpose {

namespace {

constexpr int kIndexWidth = 640;
constexpr int kIndexHeight = 480;

struct ScanNetPair {
  uint32_t scene;  // index into scene names
  uint32_t frame0, frame1;
};

class ScanNetDataset : public PairDataset {
 public:
  ScanNetDataset(const DataOptions& options, const std::string& split);
  size_t Size() const override { return pairs_.size(); }
  PairSample Get(size_t index) const override;
  std::vector<std::pair<size_t, size_t>> Subsets() const override { return subsets_; }
  int SamplesPerSubset() const override { return samples_per_subset_; }

 private:
  void ReadIntrinsics(const std::string& path);
  void ReadPairNpz(const std::string& path, const std::string& split, double min_overlap);
  uint32_t SceneIndex(const std::string& name);
  PairView View(const std::string& scene, uint32_t frame, const Eigen::Matrix3d& K) const;

  std::string image_root_;
  int samples_per_subset_ = 0;
  std::map<std::string, Eigen::Matrix3d> intrinsics_;
  std::string intrinsics_file_;
  std::vector<std::string> scenes_;
  std::map<std::string, uint32_t> scene_index_;
  std::vector<ScanNetPair> pairs_;
  std::vector<std::pair<size_t, size_t>> subsets_;
};

std::string SceneName(int scene, int sub) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "scene%04d_%02d", scene, sub);
  return buffer;
}

ScanNetDataset::ScanNetDataset(const DataOptions& options, const std::string& split) {
  const bool train = split == "train";
  const std::string index =
      train ? data::Or(options.index, data::JoinPath(options.root, "index"))
            : data::Or(options.test_index, data::JoinPath(options.root, "scannet_test_1500"));
  image_root_ = data::JoinPath(options.root, train ? "train" : "test");
  const std::string npz_root = train ? data::JoinPath(index, "scene_data/train") : index;
  const std::string list = train ? data::JoinPath(index, "scene_data/train_list/scannet_all.txt")
                                 : data::JoinPath(index, "scannet_test.txt");
  ReadIntrinsics(data::JoinPath(index, "intrinsics.npz"));
  samples_per_subset_ = train ? options.scannet.samples_per_subset : 0;
  const double min_overlap =
      train ? options.scannet.min_overlap_train : options.scannet.min_overlap_test;
  for (const auto& name : data::ReadListFile(list)) {
    ReadPairNpz(data::JoinPath(npz_root, name), split, min_overlap);
  }
  data::CheckNotEmpty(pairs_.size(), "scannet " + list, split);
}

void ScanNetDataset::ReadIntrinsics(const std::string& path) {
  data::RequireFile(path, "scannet intrinsics");
  intrinsics_file_ = path;
  for (const auto& [scene, array] : ReadNpz(path)) {
    data::CheckShape(array, {3, 3}, path + ":" + scene);
    const Eigen::Matrix3d K = data::Matrix3FromRowMajor(data::NpyDoubles(array, scene).data());
    geometry::CheckIntrinsics(K, path + ":" + scene);
    intrinsics_[scene] = K;
  }
}

uint32_t ScanNetDataset::SceneIndex(const std::string& name) {
  const auto it = scene_index_.find(name);
  if (it != scene_index_.end()) return it->second;
  SRPOSE_CHECK(intrinsics_.count(name), intrinsics_file_, ": no intrinsics for ", name);
  scenes_.push_back(name);
  return scene_index_[name] = static_cast<uint32_t>(scenes_.size() - 1);
}

// The score filter skips only 'val' (docs/DATA.md 2.5): test filters when a score exists.
void ScanNetDataset::ReadPairNpz(const std::string& path, const std::string& split,
                                 double min_overlap) {
  data::RequireFile(path, "scannet pair npz");
  const NpzArrays arrays = ReadNpz(path);
  const NpyArray& names = Member(arrays, "name", path);
  data::CheckShape(names, {-1, 4}, path + ":name");
  const std::vector<int64_t> name = data::NpyInts(names, path + ":name");
  const size_t n = static_cast<size_t>(names.shape[0]);
  std::vector<double> score;
  if (split != "val" && arrays.count("score")) {
    data::CheckShape(arrays.at("score"), {static_cast<int64_t>(n)}, path + ":score");
    score = data::NpyDoubles(arrays.at("score"), path + ":score");
  }
  const size_t begin = pairs_.size();
  for (size_t i = 0; i < n; ++i) {
    if (!score.empty() && !(score[i] > min_overlap)) continue;
    const int64_t* row = &name[4 * i];
    const uint32_t scene =
        SceneIndex(SceneName(static_cast<int>(row[0]), static_cast<int>(row[1])));
    pairs_.push_back({scene, static_cast<uint32_t>(row[2]), static_cast<uint32_t>(row[3])});
  }
  if (pairs_.size() > begin) subsets_.emplace_back(begin, pairs_.size());
}

// cam_from_world = inverse of the checked world_from_cam matrix of a pose file (a general
// 4x4 inverse in float64, as the original).
geometry::Pose ReadCamFromWorld(const std::string& path) {
  const std::vector<double> v = data::ReadNumbers(path, 16);
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) m(r, c) = v[4 * r + c];
  }
  const geometry::Pose pose = geometry::PoseFromMatrix(m);
  geometry::CheckPose(pose, path);
  SRPOSE_CHECK(m.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1)), path,
               ": last row of the pose must be 0 0 0 1");
  return geometry::PoseFromMatrix(m.inverse());
}

PairView ScanNetDataset::View(const std::string& scene, uint32_t frame,
                              const Eigen::Matrix3d& K) const {
  PairView view;
  const std::string base = scene + "/";
  view.name = base + "color/" + std::to_string(frame) + ".jpg";
  view.image_path = data::JoinPath(image_root_, view.name);
  view.depth_path = data::JoinPath(image_root_, base + "depth/" + std::to_string(frame) + ".png");
  std::tie(view.camera.width, view.camera.height) = data::ImageSize(view.image_path);
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  S(0, 0) = static_cast<double>(view.camera.width) / kIndexWidth;
  S(1, 1) = static_cast<double>(view.camera.height) / kIndexHeight;
  view.camera.K = S * K;
  return view;
}

PairSample ScanNetDataset::Get(size_t index) const {
  SRPOSE_CHECK(index < pairs_.size(), "scannet: pair index ", index, " out of range");
  const ScanNetPair& p = pairs_[index];
  const std::string& scene = scenes_[p.scene];
  const Eigen::Matrix3d& K = intrinsics_.at(scene);
  PairSample sample;
  sample.scene = scene;
  sample.id = scene + "/" + std::to_string(p.frame0) + "_" + std::to_string(p.frame1);
  sample.view0 = View(scene, p.frame0, K);
  sample.view1 = View(scene, p.frame1, K);
  const auto pose_path = [&](uint32_t f) {
    return data::JoinPath(image_root_, scene + "/pose/" + std::to_string(f) + ".txt");
  };
  const geometry::Pose cam0_from_world = ReadCamFromWorld(pose_path(p.frame0));
  const geometry::Pose cam1_from_world = ReadCamFromWorld(pose_path(p.frame1));
  const geometry::Pose T_0to1 = geometry::RelativePose(cam0_from_world, cam1_from_world);
  sample.T_0to1.R = T_0to1.R.cast<float>().cast<double>();
  sample.T_0to1.t = T_0to1.t.cast<float>().cast<double>();
  return sample;
}

}  // namespace

std::unique_ptr<PairDataset> MakeScanNetDataset(const DataOptions& options,
                                                const std::string& split) {
  return std::make_unique<ScanNetDataset>(options, split);
}

}  // namespace srpose
