// Niantic map-free relocalisation (docs/DATA.md 7).
//
// <root>/<split>/<scene>/{intrinsics.txt, poses.txt, overlaps.npz (train), seqK/...}.
// poses.txt holds cam_from_world as (qw qx qy qz tx ty tz), Hamilton. A scene with
// overlaps.npz yields its rows with min_overlap < overlap < max_overlap (both strict) and
// T_0to1 = E_1 E_0^-1; a scene without it yields (seq0/frame_00000.jpg, every seq1 frame
// in poses.txt order), with T_0to1 = the query's own entry (the reference is the
// identity), every val_stride-th query in val. K is rescaled to the (width, height) target
// by S = [[sx, 0, sx/2 - 0.5], [0, sy, sy/2 - 0.5], [0, 0, 1]]. Scenes are taken in sorted
// order (the original lists the folder unsorted; only the order differs).
#include <algorithm>
#include <cctype>
#include <cstdio>

#include "srpose/core/npz.h"
#include "srpose/datasets/common.h"
#include "srpose/datasets/loaders.h"

namespace srpose {

namespace {

constexpr const char* kReference = "seq0/frame_00000.jpg";

struct MapFreeFrame {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  geometry::Pose cam_from_world;
  bool has_K = false, has_pose = false;
};

struct MapFreeScene {
  std::string name, dir;
  std::map<std::string, MapFreeFrame> frames;
  std::vector<std::string> query_order;  // seq1 frames in poses.txt order
};

struct MapFreePair {
  uint32_t scene;
  std::string name0, name1;
  std::string id;
  bool reference_query = false;  // T_0to1 is the query's own entry
};

bool Skipped(const std::string& line) {
  return line.find('#') != std::string::npos || data::SplitWhitespace(line).empty();
}

std::string FrameName(int64_t seq, int64_t frame) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "seq%lld/frame_%05lld.jpg", static_cast<long long>(seq),
                static_cast<long long>(frame));
  return buffer;
}

class MapFreeDataset : public PairDataset {
 public:
  MapFreeDataset(const DataOptions& options, const std::string& split);
  size_t Size() const override { return pairs_.size(); }
  PairSample Get(size_t index) const override;
  std::vector<std::pair<size_t, size_t>> Subsets() const override { return subsets_; }
  int SamplesPerSubset() const override { return samples_per_subset_; }

 private:
  MapFreeScene ReadScene(const std::string& dir, const std::string& name) const;
  void AddOverlapPairs(const MapFreeScene& scene, uint32_t id);
  void AddQueryPairs(const MapFreeScene& scene, uint32_t id);
  PairView View(const MapFreeScene& scene, const std::string& name) const;

  MapFreeOptions options_;
  std::string split_;
  bool augment_ = false;
  int samples_per_subset_ = 0;
  std::vector<MapFreeScene> scenes_;
  std::vector<MapFreePair> pairs_;
  std::vector<std::pair<size_t, size_t>> subsets_;
};

MapFreeDataset::MapFreeDataset(const DataOptions& options, const std::string& split)
    : options_(options.mapfree), split_(split) {
  const std::string dir = data::JoinPath(options.root, split);
  augment_ = split == "train" && options.augment;
  samples_per_subset_ = split == "train" ? options_.samples_per_subset : 0;
  for (const auto& name : data::ListDirs(dir)) {
    const auto id = static_cast<uint32_t>(scenes_.size());
    scenes_.push_back(ReadScene(data::JoinPath(dir, name), name));
    const size_t begin = pairs_.size();
    if (data::FileExists(data::JoinPath(scenes_.back().dir, "overlaps.npz"))) {
      AddOverlapPairs(scenes_.back(), id);
    } else {
      AddQueryPairs(scenes_.back(), id);
    }
    if (pairs_.size() > begin) subsets_.emplace_back(begin, pairs_.size());
  }
  data::CheckNotEmpty(pairs_.size(), "mapfree " + dir, split);
}

// S K with S the pixel-centre-preserving scaling to the target size.
Eigen::Matrix3d RescaleK(const Eigen::Matrix3d& K, double sx, double sy) {
  Eigen::Matrix3d S;
  S << sx, 0, sx / 2 - 0.5, 0, sy, sy / 2 - 0.5, 0, 0, 1;
  return S * K;
}

MapFreeScene MapFreeDataset::ReadScene(const std::string& dir, const std::string& name) const {
  MapFreeScene scene{name, dir, {}, {}};
  const std::string intrinsics = data::JoinPath(dir, "intrinsics.txt");
  data::RequireFile(intrinsics, "mapfree intrinsics");
  for (const auto& line : data::ReadLines(intrinsics)) {
    if (Skipped(line)) continue;
    const auto f = data::SplitWhitespace(line);
    SRPOSE_CHECK(f.size() == 7, intrinsics, ": expected 'frame fx fy cx cy width height', got '",
                 line, "'");
    double v[6];
    for (int i = 0; i < 6; ++i) v[i] = data::ParseDouble(f[i + 1], intrinsics);
    Eigen::Matrix3d K;
    K << v[0], 0, v[2], 0, v[1], v[3], 0, 0, 1;
    geometry::CheckIntrinsics(K, intrinsics + ": " + f[0]);
    MapFreeFrame& frame = scene.frames[f[0]];
    frame.K = RescaleK(K, options_.width / v[4], options_.height / v[5]);
    frame.has_K = true;
  }
  const std::string poses = data::JoinPath(dir, "poses.txt");
  data::RequireFile(poses, "mapfree poses");
  for (const auto& line : data::ReadLines(poses)) {
    if (Skipped(line)) continue;
    const auto f = data::SplitWhitespace(line);
    SRPOSE_CHECK(f.size() == 8, poses, ": expected 'frame qw qx qy qz tx ty tz', got '", line, "'");
    double v[7];
    for (int i = 0; i < 7; ++i) v[i] = data::ParseDouble(f[i + 1], poses);
    MapFreeFrame& frame = scene.frames[f[0]];
    frame.cam_from_world.R = geometry::QuaternionToMatrix(v[0], v[1], v[2], v[3]);
    frame.cam_from_world.t = Eigen::Vector3d(v[4], v[5], v[6]);
    geometry::CheckPose(frame.cam_from_world, poses + ": " + f[0]);
    frame.has_pose = true;
    if (f[0].rfind("seq1/", 0) == 0) scene.query_order.push_back(f[0]);
  }
  return scene;
}

void MapFreeDataset::AddOverlapPairs(const MapFreeScene& scene, uint32_t id) {
  const std::string file = data::JoinPath(scene.dir, "overlaps.npz");
  const NpzArrays arrays = ReadNpz(file);
  const NpyArray& idxs = Member(arrays, "idxs", file);
  data::CheckShape(idxs, {-1, 4}, file + ":idxs");
  const NpyArray& overlaps = Member(arrays, "overlaps", file);
  data::CheckShape(overlaps, {idxs.shape[0]}, file + ":overlaps");
  const auto rows = data::NpyInts(idxs, file + ":idxs");
  const auto overlap = data::NpyDoubles(overlaps, file + ":overlaps");
  for (size_t i = 0; i < overlap.size(); ++i) {
    if (!(overlap[i] > options_.min_overlap && overlap[i] < options_.max_overlap)) continue;
    const int64_t* r = &rows[4 * i];
    MapFreePair pair{id, FrameName(r[0], r[1]), FrameName(r[2], r[3]), "", false};
    for (const auto* name : {&pair.name0, &pair.name1}) {
      const auto it = scene.frames.find(*name);
      SRPOSE_CHECK(it != scene.frames.end() && it->second.has_K && it->second.has_pose, file,
                   ": row ", i, " refers to ", *name, ", which lacks intrinsics or a pose");
    }
    pair.id = scene.name + "/" + std::to_string(i);
    pairs_.push_back(std::move(pair));
  }
}

void MapFreeDataset::AddQueryPairs(const MapFreeScene& scene, uint32_t id) {
  const std::string poses = data::JoinPath(scene.dir, "poses.txt");
  size_t references = 0;
  for (const auto& [name, frame] : scene.frames) {
    if (name.rfind("seq0/", 0) == 0 && frame.has_pose) ++references;
  }
  SRPOSE_CHECK(references == 1 && scene.frames.count(kReference), poses,
               ": expected exactly one seq0 line, ", kReference, " (found ", references, ")");
  const size_t stride = split_ == "val" ? static_cast<size_t>(options_.val_stride) : 1;
  for (size_t row = 0; row < scene.query_order.size(); row += stride) {
    const std::string& query = scene.query_order[row];
    SRPOSE_CHECK(scene.frames.at(query).has_K, poses, ": ", query, " has no intrinsics line");
    // seq1/frame_NNNNN.jpg: the pair id is the frame number.
    const std::string digits = query.size() >= 9 ? query.substr(query.size() - 9, 5) : "";
    SRPOSE_CHECK(digits.size() == 5 && std::all_of(digits.begin(), digits.end(), ::isdigit), poses,
                 ": query name is not seq1/frame_NNNNN.jpg: ", query);
    const int frame = std::stoi(digits);
    pairs_.push_back({id, kReference, query, scene.name + "/" + std::to_string(frame), true});
  }
}

PairView MapFreeDataset::View(const MapFreeScene& scene, const std::string& name) const {
  PairView view;
  view.name = scene.name + "/" + name;
  view.image_path = data::JoinPath(scene.dir, name);
  view.depth_path = view.image_path.substr(0, view.image_path.size() - 4) + ".da.npy";
  view.camera.width = options_.width;
  view.camera.height = options_.height;
  view.camera.K = scene.frames.at(name).K;
  return view;
}

PairSample MapFreeDataset::Get(size_t index) const {
  SRPOSE_CHECK(index < pairs_.size(), "mapfree: pair index ", index, " out of range");
  const MapFreePair& p = pairs_[index];
  const MapFreeScene& scene = scenes_[p.scene];
  PairSample sample;
  sample.id = p.id;
  sample.scene = scene.name;
  sample.view0 = View(scene, p.name0);
  sample.view1 = View(scene, p.name1);
  const geometry::Pose& E0 = scene.frames.at(p.name0).cam_from_world;
  const geometry::Pose& E1 = scene.frames.at(p.name1).cam_from_world;
  // Reference/query scenes: the query's entry is T_0to1 (the reference is the identity).
  const geometry::Pose T_0to1 = p.reference_query ? E1 : geometry::RelativePose(E0, E1);
  sample.T_0to1.R = T_0to1.R.cast<float>().cast<double>();
  sample.T_0to1.t = T_0to1.t.cast<float>().cast<double>();
  sample.augment = augment_;
  return sample;
}

}  // namespace

std::unique_ptr<PairDataset> MakeMapFreeDataset(const DataOptions& options,
                                                const std::string& split) {
  return std::make_unique<MapFreeDataset>(options, split);
}

}  // namespace srpose
