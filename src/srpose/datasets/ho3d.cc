// HO3D v3 (docs/DATA.md 5).
//
// Train: every <root>/train/<SEQ> (sorted; the original lists the folder unsorted) except
// ho3d.held_out, with meta.json written by scripts/convert_ho3d_meta.py from meta/*.pkl.
// A frame is kept when camMat is given and seg/<frame>.png has >= min_mask_pixels object
// pixels (green == 255); pairs i < j of a sequence whose object rotations differ by less
// than max_angle_deg. Val / test: <test_index>/ho3d_test.json (default
// <root>/ho3d_test_3000). E = [Rodrigues(objRot) | objTrans] is object-to-camera in the
// OpenGL camera frame HO3D uses (x right, y up, -z forward), kept as is: T_0to1 = E_1 E_0^-1
// is a GL-axes pose (the released network was trained on it). K = camMat, 640x480 native.
// Model points: <root>/models/<objName>/points.xyz (YCB-Video, metres).
#include <algorithm>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "srpose/datasets/common.h"
#include "srpose/datasets/json_util.h"
#include "srpose/datasets/loaders.h"
#include "srpose/datasets/object_points.h"

namespace srpose {

namespace {

constexpr int kHo3dWidth = 640;
constexpr int kHo3dHeight = 480;

struct HO3DFrame {
  std::string name;  // frame stem, e.g. "0000"
  Eigen::Matrix3d K;
  geometry::Pose cam_from_object;  // GL axes
  Eigen::Vector4d bbox;
};

struct HO3DSequence {
  std::string name, dir, object;
  std::vector<HO3DFrame> frames;
};

struct HO3DPair {
  uint32_t sequence, i, j;
};

// Object pixels (green == 255) of a seg mask; bbox in 640x480 pixels with the original's
// (swapped, harmless for 4:3) scale factors, truncated toward zero, inclusive max corner.
bool HO3DMaskBox(const std::string& path, int min_pixels, Eigen::Vector4d* bbox) {
  const cv::Mat seg = cv::imread(path, cv::IMREAD_COLOR);
  SRPOSE_CHECK(!seg.empty(), path, ": missing or unreadable seg mask");
  int count = 0, r_min = seg.rows, r_max = -1, c_min = seg.cols, c_max = -1;
  for (int r = 0; r < seg.rows; ++r) {
    const auto* row = seg.ptr<cv::Vec3b>(r);
    for (int c = 0; c < seg.cols; ++c) {
      if (row[c][1] != 255) continue;
      ++count;
      r_min = std::min(r_min, r), r_max = std::max(r_max, r);
      c_min = std::min(c_min, c), c_max = std::max(c_max, c);
    }
  }
  if (count < min_pixels) return false;
  const double h = seg.rows, w = seg.cols;
  *bbox = Eigen::Vector4d(static_cast<int>(c_min * 480.0 / h), static_cast<int>(r_min * 640.0 / w),
                          static_cast<int>(c_max * 480.0 / h), static_cast<int>(r_max * 640.0 / w));
  return true;
}

class HO3DTrainDataset : public PairDataset {
 public:
  HO3DTrainDataset(const DataOptions& options);
  size_t Size() const override { return pairs_.size(); }
  PairSample Get(size_t index) const override;
  std::vector<std::pair<size_t, size_t>> Subsets() const override { return subsets_; }
  int SamplesPerSubset() const override { return samples_per_subset_; }

 private:
  HO3DSequence ReadSequence(const std::string& dir, const std::string& name) const;

  HO3DOptions options_;
  std::string root_;
  int samples_per_subset_;
  std::vector<HO3DSequence> sequences_;
  std::vector<HO3DPair> pairs_;
  std::vector<std::pair<size_t, size_t>> subsets_;
  ObjectPointCache points_;
};

HO3DTrainDataset::HO3DTrainDataset(const DataOptions& options)
    : options_(options.ho3d),
      root_(options.root),
      samples_per_subset_(options.ho3d.samples_per_subset) {
  const std::string train = data::JoinPath(root_, "train");
  for (const auto& name : data::ListDirs(train)) {
    const auto& held = options_.held_out;
    if (std::find(held.begin(), held.end(), name) != held.end()) continue;
    HO3DSequence seq = ReadSequence(data::JoinPath(train, name), name);
    const size_t begin = pairs_.size();
    const auto id = static_cast<uint32_t>(sequences_.size());
    for (size_t i = 0; i < seq.frames.size(); ++i) {
      for (size_t j = i + 1; j < seq.frames.size(); ++j) {
        const double angle = geometry::RotationAngleDeg(seq.frames[i].cam_from_object.R,
                                                        seq.frames[j].cam_from_object.R);
        if (angle < options_.max_angle_deg) {
          pairs_.push_back({id, static_cast<uint32_t>(i), static_cast<uint32_t>(j)});
        }
      }
    }
    sequences_.push_back(std::move(seq));
    if (pairs_.size() > begin) subsets_.emplace_back(begin, pairs_.size());
  }
  data::CheckNotEmpty(pairs_.size(), "ho3d " + train, "train");
}

HO3DSequence HO3DTrainDataset::ReadSequence(const std::string& dir, const std::string& name) const {
  const std::string file = data::JoinPath(dir, "meta.json");
  SRPOSE_CHECK(data::FileExists(file) || !data::DirExists(data::JoinPath(dir, "meta")), dir,
               ": meta/*.pkl are unconverted Python-2 pickles; run: /usr/bin/python3 "
               "scripts/convert_ho3d_meta.py ",
               root_);
  const nlohmann::json meta = data::ReadJson(file);
  SRPOSE_CHECK(meta.is_object(), file, ": expected an object keyed by frame");
  HO3DSequence seq{name, dir, "", {}};
  for (const auto& [frame, m] : meta.items()) {  // nlohmann objects iterate in sorted order
    const std::string what = file + ": " + frame;
    if (data::JsonAt(m, "camMat", what).is_null()) continue;
    HO3DFrame f;
    f.name = frame;
    f.K = data::Matrix3FromRowMajor(data::JsonNumbers(m["camMat"], 9, what + ".camMat").data());
    geometry::CheckIntrinsics(f.K, what + ".camMat");
    const auto rot = data::JsonNumbers(data::JsonAt(m, "objRot", what), 3, what + ".objRot");
    const auto trans = data::JsonNumbers(data::JsonAt(m, "objTrans", what), 3, what + ".objTrans");
    f.cam_from_object.R = geometry::AxisAngleToMatrix(Eigen::Vector3d(rot[0], rot[1], rot[2]));
    f.cam_from_object.t = Eigen::Vector3d(trans[0], trans[1], trans[2]);
    geometry::CheckPose(f.cam_from_object, what);
    if (!HO3DMaskBox(data::JoinPath(dir, "seg/" + frame + ".png"), options_.min_mask_pixels,
                     &f.bbox)) {
      continue;
    }
    if (m.contains("objName") && m["objName"].is_string()) seq.object = m["objName"];
    seq.frames.push_back(std::move(f));
  }
  return seq;
}

PairSample HO3DTrainDataset::Get(size_t index) const {
  SRPOSE_CHECK(index < pairs_.size(), "ho3d: pair index ", index, " out of range");
  const HO3DPair& p = pairs_[index];
  const HO3DSequence& seq = sequences_[p.sequence];
  const HO3DFrame& f0 = seq.frames[p.i];
  const HO3DFrame& f1 = seq.frames[p.j];
  PairSample sample;
  sample.scene = seq.name;
  sample.id = seq.name + "/" + f0.name + "_" + f1.name;
  for (auto [view, f] : {std::pair{&sample.view0, &f0}, std::pair{&sample.view1, &f1}}) {
    view->name = "train/" + seq.name + "/rgb/" + f->name + ".jpg";
    view->image_path = data::JoinPath(root_, view->name);
    view->depth_path = data::JoinPath(seq.dir, "depth/" + f->name + ".png");
    view->camera.width = kHo3dWidth;
    view->camera.height = kHo3dHeight;
    view->camera.K = f->K;
  }
  const geometry::Pose T_0to1 = geometry::RelativePose(f0.cam_from_object, f1.cam_from_object);
  sample.T_0to1.R = T_0to1.R.cast<float>().cast<double>();
  sample.T_0to1.t = T_0to1.t.cast<float>().cast<double>();
  sample.bbox0 = f0.bbox;
  const std::string points = data::JoinPath(root_, "models/" + seq.object + "/points.xyz");
  if (!seq.object.empty() && data::FileExists(points)) {
    sample.object_points = points_.Get(points, ReadXyzPoints);
  }
  return sample;
}

// Val / test: the official pair JSON; the model points are required (ADD / ADD-S).
class HO3DTestDataset : public PairDataset {
 public:
  HO3DTestDataset(const DataOptions& options, const std::string& split);
  size_t Size() const override { return samples_.size(); }
  PairSample Get(size_t index) const override;

 private:
  PairSample ParseRecord(const nlohmann::json& r, const std::string& what) const;

  std::string root_;
  std::vector<PairSample> samples_;
  std::vector<std::string> point_files_;
  ObjectPointCache points_;
};

HO3DTestDataset::HO3DTestDataset(const DataOptions& options, const std::string& split)
    : root_(options.root) {
  const std::string file = data::JoinPath(
      data::Or(options.test_index, data::JoinPath(root_, "ho3d_test_3000")), "ho3d_test.json");
  const nlohmann::json j = data::ReadJson(file);
  SRPOSE_CHECK(j.is_object(), file, ": expected an object keyed \"0\" ... \"N-1\"");
  for (size_t i = 0; i < j.size(); ++i) {
    const std::string key = std::to_string(i);
    const std::string what = file + ": " + key;
    samples_.push_back(ParseRecord(data::JsonAt(j, key, file), what));
    samples_.back().id = key;
    const std::string name = samples_.back().scene;
    point_files_.push_back(data::JoinPath(root_, "models/" + name + "/points.xyz"));
    data::RequireFile(point_files_.back(),
                      what + ": model points of " + name + " (YCB-Video models/<name>/points.xyz)");
  }
  data::CheckNotEmpty(samples_.size(), file, split);
}

PairSample HO3DTestDataset::ParseRecord(const nlohmann::json& r, const std::string& what) const {
  PairSample s = data::ParseObjectTestPair(r, root_, kHo3dWidth, kHo3dHeight, what);
  const auto& obj = data::JsonAt(r, "objName", what);
  s.scene = data::JsonString(obj.is_array() && !obj.empty() ? obj[0] : obj, what + ".objName");
  return s;
}

PairSample HO3DTestDataset::Get(size_t index) const {
  SRPOSE_CHECK(index < samples_.size(), "ho3d: pair index ", index, " out of range");
  PairSample s = samples_[index];
  s.object_points = points_.Get(point_files_[index], ReadXyzPoints);
  return s;
}

}  // namespace

std::unique_ptr<PairDataset> MakeHO3DDataset(const DataOptions& options, const std::string& split) {
  if (split == "train") return std::make_unique<HO3DTrainDataset>(options);
  return std::make_unique<HO3DTestDataset>(options, split);
}

}  // namespace srpose
