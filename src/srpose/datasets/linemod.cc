// Linemod, BOP `lm` layout (docs/DATA.md 6).
//
// Train: for object 1..num_objects and PBR scene 0..num_scenes-1 (missing folders skipped),
// the frames of <root>/train_pbr/<scene:06d> (ascending) where the object has
// visib_fract >= min_visible_fraction; E = [cam_R_m2c | cam_t_m2c / 1000] (object to
// camera, metres, OpenCV axes), bbox = bbox_visib as (x, y, x + w, y + h), K = cam_K.
// Pairs i < j with rotation angle < max_angle_deg, one subset per (object, scene); an
// (object, scene) is skipped when the object is absent from any frame of the scene, as the
// original. Val / test: <test_index>/linemod_test.json (default <root>/linemod_test_1500).
// Model points: <root>/models_eval/obj_<id:06d>.ply vertices / 1000 (metres).
#include <cstdio>

#include "srpose/datasets/common.h"
#include "srpose/datasets/json_util.h"
#include "srpose/datasets/loaders.h"
#include "srpose/datasets/object_points.h"

namespace srpose {

namespace {

constexpr int kLinemodWidth = 640;
constexpr int kLinemodHeight = 480;

std::string Pad6(int64_t value) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%06lld", static_cast<long long>(value));
  return buffer;
}

std::string ModelPath(const std::string& root, int object) {
  return data::JoinPath(root, "models_eval/obj_" + Pad6(object) + ".ply");
}

PointList ReadBopModel(const std::string& path) { return ReadPlyPoints(path, 1e-3); }

struct LinemodFrame {
  int frame = 0;
  int instance = 0;  // index k of the object in scene_gt (mask_visib/<f>_<k>.png)
  Eigen::Matrix3d K;
  geometry::Pose cam_from_object;
  Eigen::Vector4d bbox;
};

struct LinemodSubset {
  int object = 0, scene = 0;
  std::vector<LinemodFrame> frames;
};

struct LinemodPair {
  uint32_t subset, i, j;
};

// The three BOP scene files, parsed once per scene.
struct BopScene {
  std::string dir;
  nlohmann::json gt, info, camera;
  std::vector<int> frames;  // ascending
};

BopScene ReadBopScene(const std::string& dir) {
  BopScene s{dir,
             data::ReadJson(data::JoinPath(dir, "scene_gt.json")),
             data::ReadJson(data::JoinPath(dir, "scene_gt_info.json")),
             data::ReadJson(data::JoinPath(dir, "scene_camera.json")),
             {}};
  SRPOSE_CHECK(s.gt.is_object(), dir, "/scene_gt.json: expected an object keyed by frame");
  for (const auto& item : s.gt.items()) {
    s.frames.push_back(static_cast<int>(data::ParseInteger(item.key(), dir + "/scene_gt.json")));
  }
  std::sort(s.frames.begin(), s.frames.end());
  return s;
}

// The object's frames of a scene; false when the object is missing from some frame.
bool ObjectFrames(const BopScene& s, int object, double min_visible, LinemodSubset* out) {
  for (const int frame : s.frames) {
    const std::string key = std::to_string(frame);
    const std::string what = s.dir + "/scene_gt.json: " + key;
    const auto& instances = s.gt[key];
    int k = -1;
    for (size_t i = 0; i < instances.size() && k < 0; ++i) {
      if (data::JsonNumber(data::JsonAt(instances[i], "obj_id", what), what) == object) {
        k = static_cast<int>(i);
      }
    }
    if (k < 0) return false;
    const std::string info_what = s.dir + "/scene_gt_info.json: " + key;
    const auto& info_list = data::JsonAt(s.info, key, info_what);
    SRPOSE_CHECK(info_list.is_array() && static_cast<int>(info_list.size()) > k, info_what,
                 ": no entry ", k);
    const auto& info = info_list[k];
    if (data::JsonNumber(data::JsonAt(info, "visib_fract", info_what), info_what) < min_visible) {
      continue;
    }
    LinemodFrame f;
    f.frame = frame;
    f.instance = k;
    const auto& gt = instances[k];
    f.cam_from_object.R = data::Matrix3FromRowMajor(
        data::JsonNumbers(data::JsonAt(gt, "cam_R_m2c", what), 9, what + ".cam_R_m2c").data());
    const auto t = data::JsonNumbers(data::JsonAt(gt, "cam_t_m2c", what), 3, what + ".cam_t_m2c");
    f.cam_from_object.t = Eigen::Vector3d(t[0], t[1], t[2]) / 1000.0;
    geometry::CheckPose(f.cam_from_object, what);
    const auto b = data::JsonNumbers(data::JsonAt(info, "bbox_visib", info_what), 4,
                                     info_what + ".bbox_visib");
    f.bbox = Eigen::Vector4d(b[0], b[1], b[0] + b[2], b[1] + b[3]);
    const std::string cam_what = s.dir + "/scene_camera.json: " + key;
    f.K = data::Matrix3FromRowMajor(
        data::JsonNumbers(data::JsonAt(data::JsonAt(s.camera, key, cam_what), "cam_K", cam_what), 9,
                          cam_what + ".cam_K")
            .data());
    geometry::CheckIntrinsics(f.K, cam_what);
    out->frames.push_back(std::move(f));
  }
  return true;
}

class LinemodTrainDataset : public PairDataset {
 public:
  explicit LinemodTrainDataset(const DataOptions& options);
  size_t Size() const override { return pairs_.size(); }
  PairSample Get(size_t index) const override;
  std::vector<std::pair<size_t, size_t>> Subsets() const override { return ranges_; }
  int SamplesPerSubset() const override { return samples_per_subset_; }

 private:
  void AddPairs(LinemodSubset subset);

  std::string root_;
  double max_angle_;
  int samples_per_subset_;
  std::vector<LinemodSubset> subsets_;
  std::vector<LinemodPair> pairs_;
  std::vector<std::pair<size_t, size_t>> ranges_;
  ObjectPointCache points_;
};

LinemodTrainDataset::LinemodTrainDataset(const DataOptions& options)
    : root_(options.root),
      max_angle_(options.linemod.max_angle_deg),
      samples_per_subset_(options.linemod.samples_per_subset) {
  const LinemodOptions& o = options.linemod;
  std::vector<BopScene> scenes;
  for (int scene = 0; scene < o.num_scenes; ++scene) {
    const std::string dir = data::JoinPath(root_, "train_pbr/" + Pad6(scene));
    if (data::DirExists(dir)) scenes.push_back(ReadBopScene(dir));
  }
  SRPOSE_CHECK(!scenes.empty(), "linemod: no PBR scene folders under ",
               data::JoinPath(root_, "train_pbr"));
  for (int object = 1; object <= o.num_objects; ++object) {
    for (const BopScene& s : scenes) {
      LinemodSubset subset;
      subset.object = object;
      subset.scene = std::stoi(s.dir.substr(s.dir.size() - 6));
      if (ObjectFrames(s, object, o.min_visible_fraction, &subset)) AddPairs(std::move(subset));
    }
  }
  data::CheckNotEmpty(pairs_.size(), "linemod " + data::JoinPath(root_, "train_pbr"), "train");
}

void LinemodTrainDataset::AddPairs(LinemodSubset subset) {
  const size_t begin = pairs_.size();
  const auto id = static_cast<uint32_t>(subsets_.size());
  const auto& frames = subset.frames;
  for (size_t i = 0; i < frames.size(); ++i) {
    for (size_t j = i + 1; j < frames.size(); ++j) {
      if (geometry::RotationAngleDeg(frames[i].cam_from_object.R, frames[j].cam_from_object.R) <
          max_angle_) {
        pairs_.push_back({id, static_cast<uint32_t>(i), static_cast<uint32_t>(j)});
      }
    }
  }
  subsets_.push_back(std::move(subset));
  if (pairs_.size() > begin) ranges_.emplace_back(begin, pairs_.size());
}

PairSample LinemodTrainDataset::Get(size_t index) const {
  SRPOSE_CHECK(index < pairs_.size(), "linemod: pair index ", index, " out of range");
  const LinemodPair& p = pairs_[index];
  const LinemodSubset& subset = subsets_[p.subset];
  const LinemodFrame& f0 = subset.frames[p.i];
  const LinemodFrame& f1 = subset.frames[p.j];
  PairSample sample;
  sample.scene = "obj" + Pad6(subset.object) + "/" + Pad6(subset.scene);
  sample.id = sample.scene + "/" + Pad6(f0.frame) + "_" + Pad6(f1.frame);
  for (auto [view, f] : {std::pair{&sample.view0, &f0}, std::pair{&sample.view1, &f1}}) {
    const std::string dir = "train_pbr/" + Pad6(subset.scene) + "/";
    view->name = dir + "rgb/" + Pad6(f->frame) + ".jpg";
    view->image_path = data::JoinPath(root_, view->name);
    view->depth_path = data::JoinPath(root_, dir + "depth/" + Pad6(f->frame) + ".png");
    view->camera.width = kLinemodWidth;
    view->camera.height = kLinemodHeight;
    view->camera.K = f->K;
  }
  const geometry::Pose T_0to1 = geometry::RelativePose(f0.cam_from_object, f1.cam_from_object);
  sample.T_0to1.R = T_0to1.R.cast<float>().cast<double>();
  sample.T_0to1.t = T_0to1.t.cast<float>().cast<double>();
  sample.bbox0 = f0.bbox;
  const std::string model = ModelPath(root_, subset.object);
  if (data::FileExists(model)) sample.object_points = points_.Get(model, ReadBopModel);
  return sample;
}

// Val / test: the released pair JSON; model points required.
class LinemodTestDataset : public PairDataset {
 public:
  LinemodTestDataset(const DataOptions& options, const std::string& split);
  size_t Size() const override { return samples_.size(); }
  PairSample Get(size_t index) const override {
    SRPOSE_CHECK(index < samples_.size(), "linemod: pair index ", index, " out of range");
    PairSample s = samples_[index];
    s.object_points = points_.Get(models_[index], ReadBopModel);
    return s;
  }

 private:
  PairSample ParseRecord(const nlohmann::json& r, const std::string& what);

  std::string root_;
  std::vector<PairSample> samples_;
  std::vector<std::string> models_;
  ObjectPointCache points_;
};

LinemodTestDataset::LinemodTestDataset(const DataOptions& options, const std::string& split)
    : root_(options.root) {
  const std::string file =
      data::JoinPath(data::Or(options.test_index, data::JoinPath(root_, "linemod_test_1500")),
                     "linemod_test.json");
  const nlohmann::json j = data::ReadJson(file);
  SRPOSE_CHECK(j.is_object(), file, ": expected an object keyed \"0\" ... \"N-1\"");
  for (size_t i = 0; i < j.size(); ++i) {
    const std::string key = std::to_string(i);
    samples_.push_back(ParseRecord(data::JsonAt(j, key, file), file + ": " + key));
    samples_.back().id = key;
  }
  data::CheckNotEmpty(samples_.size(), file, split);
}

PairSample LinemodTestDataset::ParseRecord(const nlohmann::json& r, const std::string& what) {
  PairSample s = data::ParseObjectTestPair(r, root_, kLinemodWidth, kLinemodHeight, what);
  // test/<obj:06d>/rgb/<frame>.png: the object id is the second path component.
  const std::string& name = s.view0.name;
  const size_t a = name.find('/'), b = name.find('/', a + 1);
  SRPOSE_CHECK(a != std::string::npos && b != std::string::npos, what, ": pair name '", name,
               "' is not test/<obj>/rgb/<frame>.png");
  const int64_t id = data::ParseInteger(name.substr(a + 1, b - a - 1), what);
  SRPOSE_CHECK(id >= 0 && id < 1000000, what, ": object id ", id, " out of range");
  const int object = static_cast<int>(id);
  s.scene = "obj" + Pad6(object);
  models_.push_back(ModelPath(root_, object));
  data::RequireFile(models_.back(), what + ": object model");
  return s;
}

}  // namespace

std::unique_ptr<PairDataset> MakeLinemodDataset(const DataOptions& options,
                                                const std::string& split) {
  if (split == "train") return std::make_unique<LinemodTrainDataset>(options);
  return std::make_unique<LinemodTestDataset>(options, split);
}

}  // namespace srpose
