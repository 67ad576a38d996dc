// MegaDepth with the LoFTR scene infos (docs/DATA.md 3).
//
// The scene infos are Python pickles; scripts/convert_megadepth_index.py re-exports each
// <name>.npz as <name>.json next to it, and this loader reads the JSON. Train:
// <index>/scene_info_0.1_0.7 + <index>/trainvaltest_list/train_list.txt; val:
// <index>/scene_info_val_1500 + <index>/trainvaltest_list/val_list.txt (index default
// <root>/index); test: <test_index>/*.json + <test_index>/megadepth_test_1500.txt (default
// <root>/megadepth_test_1500_scene_info). Images: <root>/train (train) or <root>/test.
// poses[i] is cam_from_world; T_0to1 = P[idx1] P[idx0]^-1 in SfM units (not metric). K is
// that of the original image, whose size comes from the image header.
#include <Eigen/LU>
#include <nlohmann/json.hpp>

#include "srpose/datasets/common.h"
#include "srpose/datasets/json_util.h"
#include "srpose/datasets/loaders.h"

namespace srpose {

namespace {

struct MegaDepthImage {
  std::string path;  // relative to the image root; empty for None
  bool valid = false;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  geometry::Pose cam_from_world;
};

struct MegaDepthScene {
  std::string name;
  std::string file;
  std::vector<MegaDepthImage> images;
};

struct MegaDepthPair {
  uint32_t scene, idx0, idx1;
};

class MegaDepthDataset : public PairDataset {
 public:
  MegaDepthDataset(const DataOptions& options, const std::string& split);
  size_t Size() const override { return pairs_.size(); }
  PairSample Get(size_t index) const override;
  std::vector<std::pair<size_t, size_t>> Subsets() const override { return subsets_; }
  int SamplesPerSubset() const override { return samples_per_subset_; }

 private:
  void ReadScene(const std::string& npz_root, const std::string& name, double min_overlap);
  PairView View(const MegaDepthScene& scene, uint32_t idx) const;

  std::string image_root_;
  int samples_per_subset_ = 0;
  std::vector<MegaDepthScene> scenes_;
  std::vector<MegaDepthPair> pairs_;
  std::vector<std::pair<size_t, size_t>> subsets_;
};

MegaDepthDataset::MegaDepthDataset(const DataOptions& options, const std::string& split) {
  const std::string index = data::Or(options.index, data::JoinPath(options.root, "index"));
  std::string npz_root, list;
  if (split == "test") {
    npz_root = data::Or(options.test_index,
                        data::JoinPath(options.root, "megadepth_test_1500_scene_info"));
    list = data::JoinPath(npz_root, "megadepth_test_1500.txt");
  } else {
    const bool train = split == "train";
    npz_root = data::JoinPath(index, train ? "scene_info_0.1_0.7" : "scene_info_val_1500");
    list = data::JoinPath(
        index, train ? "trainvaltest_list/train_list.txt" : "trainvaltest_list/val_list.txt");
  }
  image_root_ = data::JoinPath(options.root, split == "train" ? "train" : "test");
  samples_per_subset_ = split == "train" ? options.megadepth.samples_per_subset : 0;
  const double min_overlap = split == "test" ? 0.0 : options.megadepth.min_overlap;
  for (const auto& name : data::ReadListFile(list)) ReadScene(npz_root, name, min_overlap);
  data::CheckNotEmpty(pairs_.size(), "megadepth " + list, split);
}

Eigen::MatrixXd JsonMatrix(const nlohmann::json& value, int rows, const std::string& what) {
  SRPOSE_CHECK(value.is_array() && value.size() == static_cast<size_t>(rows * rows), what,
               ": expected ", rows * rows, " numbers");
  Eigen::MatrixXd m(rows, rows);
  for (int i = 0; i < rows * rows; ++i) {
    SRPOSE_CHECK(value[i].is_number(), what, ": entry ", i, " is not a number");
    m(i / rows, i % rows) = value[i].get<double>();
  }
  return m;
}

std::vector<MegaDepthImage> ParseImages(const nlohmann::json& j, const std::string& file) {
  for (const char* key : {"image_paths", "intrinsics", "poses", "pair_infos"}) {
    SRPOSE_CHECK(j.contains(key) && j[key].is_array(), file, ": missing list '", key, "'");
  }
  const size_t n = j["image_paths"].size();
  SRPOSE_CHECK(j["intrinsics"].size() == n && j["poses"].size() == n, file,
               ": image_paths, intrinsics and poses differ in length");
  std::vector<MegaDepthImage> images(n);
  for (size_t i = 0; i < n; ++i) {
    const auto& path = j["image_paths"][i];
    const auto& K = j["intrinsics"][i];
    const auto& pose = j["poses"][i];
    if (path.is_null() || K.is_null() || pose.is_null()) continue;
    const std::string what = file + ": image " + std::to_string(i);
    SRPOSE_CHECK(path.is_string(), what, ": image path is not a string");
    images[i].path = path.get<std::string>();
    images[i].K = JsonMatrix(K, 3, what + " intrinsics");
    images[i].cam_from_world = geometry::PoseFromMatrix(JsonMatrix(pose, 4, what + " pose"));
    geometry::CheckIntrinsics(images[i].K, what);
    geometry::CheckPose(images[i].cam_from_world, what);
    images[i].valid = true;
  }
  return images;
}

void MegaDepthDataset::ReadScene(const std::string& npz_root, const std::string& name,
                                 double min_overlap) {
  const std::string npz = data::JoinPath(npz_root, name + ".npz");
  const std::string file = data::JoinPath(npz_root, name + ".json");
  if (!data::FileExists(file)) {
    SRPOSE_CHECK(!data::FileExists(npz) || !data::LooksLikePickle(npz), npz,
                 ": is an unconverted Python pickle; run: /usr/bin/python3 "
                 "scripts/convert_megadepth_index.py ",
                 npz_root);
    SRPOSE_FAIL("megadepth scene info not found: ", file, " (convert ", npz,
                " with scripts/convert_megadepth_index.py)");
  }
  const nlohmann::json j = data::ReadJson(file);
  SRPOSE_CHECK(j.is_object(), file, ": expected a JSON object");
  MegaDepthScene scene{name, file, ParseImages(j, file)};
  const size_t begin = pairs_.size();
  const auto scene_id = static_cast<uint32_t>(scenes_.size());
  for (size_t k = 0; k < j["pair_infos"].size(); ++k) {
    const auto& p = j["pair_infos"][k];
    const std::string what = file + ": pair_infos[" + std::to_string(k) + "]";
    SRPOSE_CHECK(p.is_array() && p.size() == 3 && p[0].is_number_integer() &&
                     p[1].is_number_integer() && p[2].is_number(),
                 what, ": expected [idx0, idx1, overlap]");
    if (!(p[2].get<double>() > min_overlap)) continue;
    const int64_t i0 = p[0].get<int64_t>(), i1 = p[1].get<int64_t>();
    const auto n = static_cast<int64_t>(scene.images.size());
    SRPOSE_CHECK(i0 >= 0 && i0 < n && i1 >= 0 && i1 < n, what, ": index out of range");
    SRPOSE_CHECK(scene.images[i0].valid && scene.images[i1].valid, what,
                 ": refers to an image without path, intrinsics or pose");
    pairs_.push_back({scene_id, static_cast<uint32_t>(i0), static_cast<uint32_t>(i1)});
  }
  scenes_.push_back(std::move(scene));
  if (pairs_.size() > begin) subsets_.emplace_back(begin, pairs_.size());
}

PairView MegaDepthDataset::View(const MegaDepthScene& scene, uint32_t idx) const {
  const MegaDepthImage& image = scene.images[idx];
  PairView view;
  view.name = image.path;
  view.image_path = data::JoinPath(image_root_, image.path);
  std::tie(view.camera.width, view.camera.height) = data::ImageSize(view.image_path);
  view.camera.K = image.K;
  return view;
}

PairSample MegaDepthDataset::Get(size_t index) const {
  SRPOSE_CHECK(index < pairs_.size(), "megadepth: pair index ", index, " out of range");
  const MegaDepthPair& p = pairs_[index];
  const MegaDepthScene& scene = scenes_[p.scene];
  PairSample sample;
  sample.scene = scene.name;
  sample.id = scene.name + "/" + std::to_string(p.idx0) + "_" + std::to_string(p.idx1);
  sample.view0 = View(scene, p.idx0);
  sample.view1 = View(scene, p.idx1);
  // float32 values, as the released loader's tensors hold them.
  sample.T_0to1 = geometry::RoundedToFloat32(geometry::RelativePose(
      scene.images[p.idx0].cam_from_world, scene.images[p.idx1].cam_from_world));
  sample.metric = false;
  return sample;
}

}  // namespace

std::unique_ptr<PairDataset> MakeMegaDepthDataset(const DataOptions& options,
                                                  const std::string& split) {
  return std::make_unique<MegaDepthDataset>(options, split);
}

}  // namespace srpose
