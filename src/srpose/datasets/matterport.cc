// Matterport3D, SparsePlanes split (docs/DATA.md 4).
//
// <index>/cached_set_{train,val,test}.json (index default <root>/mp3d_planercnn_json);
// images <root>/rgb/<house>/<id>.png, native 640x480. rel_pose (q = (w, x, y, z), p) is
// taken as the inverse of T_0to1, literally as the original: q is negated when w < 0 and
// normalised, R_q = quat2mat(q), then R_0to1 = R_q^T and t_0to1 = -R_q^T p. No axis flip.
// K is fixed: fx = fy = 517.97, cx = 320, cy = 240.
#include <cmath>

#include "srpose/datasets/common.h"
#include "srpose/datasets/json_util.h"
#include "srpose/datasets/loaders.h"

namespace srpose {

namespace {

constexpr int kMatterportWidth = 640;
constexpr int kMatterportHeight = 480;

// "/Pool1/users/jinlinyi/dataset/mp3d_rpnet_v4_sep20/rgb/<house>/<id>.png" -> the fields
// after the first six of the '/'-split ("rgb/<house>/<id>.png").
std::string StripAuthorPrefix(const std::string& file_name, const std::string& what) {
  std::vector<std::string> fields;
  size_t start = 0;
  while (true) {
    const size_t slash = file_name.find('/', start);
    fields.push_back(file_name.substr(start, slash - start));
    if (slash == std::string::npos) break;
    start = slash + 1;
  }
  SRPOSE_CHECK(fields.size() > 6, what, ": file_name '", file_name,
               "' has fewer than 7 '/'-separated fields");
  std::string out;
  for (size_t i = 6; i < fields.size(); ++i) out += (i > 6 ? "/" : "") + fields[i];
  return out;
}

Eigen::Matrix3d MatterportK() {
  Eigen::Matrix3d K;
  K << 517.97, 0, 320, 0, 517.97, 240, 0, 0, 1;
  return K;
}

PairView MatterportView(const nlohmann::json& record, const std::string& key,
                        const std::string& root, const std::string& what) {
  const auto& image = data::JsonAt(record, key, what);
  PairView view;
  view.name = StripAuthorPrefix(
      data::JsonString(data::JsonAt(image, "file_name", what + "." + key), what + ".file_name"),
      what + "." + key);
  view.image_path = data::JoinPath(root, view.name);
  view.camera.width = kMatterportWidth;
  view.camera.height = kMatterportHeight;
  view.camera.K = MatterportK();
  return view;
}

PairSample MatterportPair(const nlohmann::json& record, const std::string& root,
                          const std::string& what) {
  PairSample sample;
  sample.view0 = MatterportView(record, "0", root, what);
  sample.view1 = MatterportView(record, "1", root, what);
  const auto& rel = data::JsonAt(record, "rel_pose", what);
  const auto p = data::JsonNumbers(data::JsonAt(rel, "position", what + ".rel_pose"), 3,
                                   what + ".rel_pose.position");
  auto q = data::JsonNumbers(data::JsonAt(rel, "rotation", what + ".rel_pose"), 4,
                             what + ".rel_pose.rotation");
  if (q[0] < 0) {
    for (double& c : q) c = -c;
  }
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  SRPOSE_CHECK(std::isfinite(norm) && norm > 0, what, ".rel_pose.rotation: not a quaternion");
  // rel_pose is camera 0 in camera 1's frame (cam1_from_cam0 inverted); float32 values, as
  // the released loader's tensors hold them.
  const geometry::Pose cam0_in_cam1{geometry::QuaternionToMatrix(q[0], q[1], q[2], q[3]),
                                    Eigen::Vector3d(p[0], p[1], p[2])};
  sample.T_0to1 = geometry::RoundedToFloat32(cam0_in_cam1.Inverse());
  geometry::CheckPose(sample.T_0to1, what + ".rel_pose");
  const std::string house = sample.view0.name.substr(0, sample.view0.name.rfind('/'));
  sample.scene = house.substr(house.find('/') + 1);
  return sample;
}

}  // namespace

std::unique_ptr<PairDataset> MakeMatterportDataset(const DataOptions& options,
                                                   const std::string& split) {
  const std::string index =
      data::Or(options.index, data::JoinPath(options.root, "mp3d_planercnn_json"));
  const std::string file = data::JoinPath(index, "cached_set_" + split + ".json");
  const nlohmann::json j = data::ReadJson(file);
  const auto& records = data::JsonAt(j, "data", file);
  SRPOSE_CHECK(records.is_array(), file, ": 'data' must be a list");
  std::vector<PairSample> samples;
  for (size_t i = 0; i < records.size(); ++i) {
    const std::string what = file + ": data[" + std::to_string(i) + "]";
    samples.push_back(MatterportPair(records[i], options.root, what));
    samples.back().id = std::to_string(i);
    samples.back().augment = split == "train" && options.augment;
  }
  data::CheckNotEmpty(samples.size(), file, split);
  return std::make_unique<data::VectorDataset>(std::move(samples),
                                               std::vector<std::pair<size_t, size_t>>{}, 0);
}

}  // namespace srpose
