// Custom data from a COLMAP sparse model (cameras, images, points3D; .bin or .txt).
//
// COLMAP's images hold cam_from_world as (qw qx qy qz) Hamilton + t, X_c = R X_w + t; so
// T_0to1 = E_1 E_0^-1. Camera models SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL,
// OPENCV and FULL_OPENCV give K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]; distortion is
// ignored, with a warning. Pairs (i < j in image-id order) share >= min_shared_points 3D
// points (from the points3D tracks) with overlap = shared / min(points_i, points_j) in
// [min_overlap, max_overlap]. Pair k is val when k % val_every == 0, else train; test is
// every pair. One subset (the whole model).
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <set>

#include "srpose/core/file_io.h"
#include "srpose/datasets/common.h"
#include "srpose/datasets/loaders.h"

namespace srpose {

namespace {

struct ColmapCamera {
  int width = 0, height = 0;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  bool distorted = false;
};

struct ColmapImage {
  int64_t id = 0;
  std::string name;
  int64_t camera = 0;
  geometry::Pose cam_from_world;
};

struct ColmapModel {
  std::map<int64_t, ColmapCamera> cameras;
  std::vector<ColmapImage> images;           // sorted by id
  std::vector<std::vector<int64_t>> tracks;  // image ids seeing each 3D point
};

// Model name -> (number of parameters, focal parameters: 1 = f, 2 = fx fy).
struct CameraModel {
  const char* name;
  int id, params, focals;
};
constexpr CameraModel kModels[] = {{"SIMPLE_PINHOLE", 0, 3, 1}, {"PINHOLE", 1, 4, 2},
                                   {"SIMPLE_RADIAL", 2, 4, 1},  {"RADIAL", 3, 5, 1},
                                   {"OPENCV", 4, 8, 2},         {"FULL_OPENCV", 6, 12, 2}};

const CameraModel& FindModel(const std::string& name, int id, const std::string& file) {
  for (const auto& m : kModels) {
    if (name == m.name || (name.empty() && id == m.id)) return m;
  }
  SRPOSE_FAIL(file, ": unsupported camera model ", name.empty() ? std::to_string(id) : name,
              " (supported: SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV)");
}

ColmapCamera MakeCamera(const CameraModel& m, int width, int height, const std::vector<double>& p,
                        const std::string& what) {
  SRPOSE_CHECK(static_cast<int>(p.size()) == m.params, what, ": ", m.name, " needs ", m.params,
               " parameters, got ", p.size());
  ColmapCamera c;
  c.width = width;
  c.height = height;
  const double fx = p[0], fy = m.focals == 2 ? p[1] : p[0];
  const double cx = p[m.focals], cy = p[m.focals + 1];
  c.K << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  for (int i = m.focals + 2; i < m.params; ++i) c.distorted |= p[i] != 0;
  geometry::CheckIntrinsics(c.K, what);
  SRPOSE_CHECK(width > 0 && height > 0, what, ": image size ", width, "x", height);
  return c;
}

std::vector<std::vector<std::string>> TextRows(const std::string& path, bool keep_empty) {
  std::vector<std::vector<std::string>> rows;
  for (const auto& line : data::ReadLines(path)) {
    if (!line.empty() && line[0] == '#') continue;
    auto tokens = data::SplitWhitespace(line);
    if (!tokens.empty() || keep_empty) rows.push_back(std::move(tokens));
  }
  return rows;
}

void ReadCamerasText(const std::string& path, ColmapModel* model) {
  for (const auto& f : TextRows(path, false)) {
    SRPOSE_CHECK(f.size() >= 4, path, ": camera line needs ID MODEL WIDTH HEIGHT PARAMS");
    std::vector<double> params;
    for (size_t i = 4; i < f.size(); ++i) params.push_back(data::ParseDouble(f[i], path));
    const int64_t id = data::ParseInteger(f[0], path);
    const int64_t width = data::ParseInteger(f[2], path), height = data::ParseInteger(f[3], path);
    SRPOSE_CHECK(width > 0 && height > 0 && width < (1 << 20) && height < (1 << 20), path,
                 ": camera ", f[0], ": image size ", f[2], "x", f[3]);
    model->cameras[id] = MakeCamera(FindModel(f[1], -1, path), static_cast<int>(width),
                                    static_cast<int>(height), params, path + ": camera " + f[0]);
  }
}

ColmapImage ParseImageLine(const std::vector<std::string>& f, const std::string& path) {
  SRPOSE_CHECK(f.size() >= 10, path, ": image line needs ID QW QX QY QZ TX TY TZ CAMERA_ID NAME");
  double v[8];
  for (int i = 0; i < 8; ++i) v[i] = data::ParseDouble(f[i + 1], path);
  ColmapImage image;
  image.id = data::ParseInteger(f[0], path);
  image.cam_from_world.R = geometry::QuaternionToMatrix(v[0], v[1], v[2], v[3]);
  image.cam_from_world.t = Eigen::Vector3d(v[4], v[5], v[6]);
  image.camera = data::ParseInteger(f[8], path);
  image.name = f[9];
  for (size_t i = 10; i < f.size(); ++i) image.name += " " + f[i];
  return image;
}

void ReadImagesText(const std::string& path, ColmapModel* model) {
  const auto rows = TextRows(path, true);
  for (size_t i = 0; i < rows.size(); ++i) {
    if (rows[i].empty()) continue;  // an empty POINTS2D line after a header line
    model->images.push_back(ParseImageLine(rows[i], path));
    ++i;  // skip the POINTS2D line
  }
}

void ReadPointsText(const std::string& path, ColmapModel* model) {
  for (const auto& f : TextRows(path, false)) {
    SRPOSE_CHECK(f.size() >= 8 && (f.size() - 8) % 2 == 0, path,
                 ": point line needs ID X Y Z R G B ERROR (IMAGE_ID POINT2D_IDX)*");
    std::vector<int64_t> track;
    for (size_t i = 8; i < f.size(); i += 2) {
      track.push_back(data::ParseInteger(f[i], path));
    }
    model->tracks.push_back(std::move(track));
  }
}

// Little-endian binary reader over a whole file, refusing reads past the end.
class BinaryReader {
 public:
  explicit BinaryReader(const std::string& path) : path_(path), bytes_(ReadFile(path)) {}
  template <class T>
  T Read() {
    T value;
    Need(sizeof(T));
    std::memcpy(&value, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return value;
  }
  std::string ReadString() {
    const size_t end = bytes_.find('\0', pos_);
    SRPOSE_CHECK(end != std::string::npos, path_, ": truncated (unterminated name)");
    std::string s = bytes_.substr(pos_, end - pos_);
    pos_ = end + 1;
    return s;
  }
  void Skip(uint64_t n) {
    Need(n);
    pos_ += n;
  }

 private:
  void Need(uint64_t n) const {
    SRPOSE_CHECK(n <= bytes_.size() - pos_, path_, ": truncated binary model file");
  }
  std::string path_;
  std::string bytes_;
  size_t pos_ = 0;
};

void ReadCamerasBinary(const std::string& path, ColmapModel* model) {
  BinaryReader in(path);
  const auto n = in.Read<uint64_t>();
  for (uint64_t k = 0; k < n; ++k) {
    const auto id = in.Read<int32_t>();
    const CameraModel& m = FindModel("", in.Read<int32_t>(), path);
    const auto width = in.Read<uint64_t>();
    const auto height = in.Read<uint64_t>();
    std::vector<double> params(m.params);
    for (double& p : params) p = in.Read<double>();
    model->cameras[id] = MakeCamera(m, static_cast<int>(width), static_cast<int>(height), params,
                                    path + ": camera " + std::to_string(id));
  }
}

void ReadImagesBinary(const std::string& path, ColmapModel* model) {
  BinaryReader in(path);
  const auto n = in.Read<uint64_t>();
  for (uint64_t k = 0; k < n; ++k) {
    ColmapImage image;
    image.id = in.Read<int32_t>();
    double v[7];
    for (double& x : v) x = in.Read<double>();
    image.cam_from_world.R = geometry::QuaternionToMatrix(v[0], v[1], v[2], v[3]);
    image.cam_from_world.t = Eigen::Vector3d(v[4], v[5], v[6]);
    image.camera = in.Read<int32_t>();
    image.name = in.ReadString();
    in.Skip(in.Read<uint64_t>() * 24);  // POINTS2D: x, y (double), point3D_id (int64)
    model->images.push_back(std::move(image));
  }
}

void ReadPointsBinary(const std::string& path, ColmapModel* model) {
  BinaryReader in(path);
  const auto n = in.Read<uint64_t>();
  for (uint64_t k = 0; k < n; ++k) {
    in.Skip(8 + 24 + 3 + 8);  // id, xyz, rgb, error
    const auto length = in.Read<uint64_t>();
    std::vector<int64_t> track;
    for (uint64_t i = 0; i < length; ++i) {
      track.push_back(in.Read<int32_t>());
      in.Read<int32_t>();
    }
    model->tracks.push_back(std::move(track));
  }
}

ColmapModel ReadModel(const std::string& dir) {
  ColmapModel model;
  const bool binary = data::FileExists(data::JoinPath(dir, "cameras.bin"));
  const std::string ext = binary ? ".bin" : ".txt";
  const auto file = [&](const char* name) {
    const std::string path = data::JoinPath(dir, name + ext);
    data::RequireFile(path, "COLMAP model file");
    return path;
  };
  if (binary) {
    ReadCamerasBinary(file("cameras"), &model);
    ReadImagesBinary(file("images"), &model);
    ReadPointsBinary(file("points3D"), &model);
  } else {
    ReadCamerasText(file("cameras"), &model);
    ReadImagesText(file("images"), &model);
    ReadPointsText(file("points3D"), &model);
  }
  std::sort(model.images.begin(), model.images.end(),
            [](const ColmapImage& a, const ColmapImage& b) { return a.id < b.id; });
  for (const auto& image : model.images) {
    const std::string what = dir + "/images" + ext + ": image " + std::to_string(image.id);
    SRPOSE_CHECK(model.cameras.count(image.camera), what, " refers to missing camera ",
                 image.camera);
    geometry::CheckPose(image.cam_from_world, what);
  }
  return model;
}

struct ColmapPair {
  uint32_t i, j;
  int shared;
};

// Co-visibility from the tracks: pairs of image indices (into model.images) and counts.
std::vector<ColmapPair> CovisiblePairs(const ColmapModel& model, const ColmapOptions& o) {
  std::map<int64_t, uint32_t> index;
  for (size_t i = 0; i < model.images.size(); ++i) index[model.images[i].id] = i;
  std::vector<int> points(model.images.size(), 0);
  std::map<std::pair<uint32_t, uint32_t>, int> shared;
  for (const auto& track : model.tracks) {
    std::set<uint32_t> seen;
    for (const int64_t id : track) {
      if (index.count(id)) seen.insert(index.at(id));
    }
    for (const uint32_t i : seen) ++points[i];
    for (auto a = seen.begin(); a != seen.end(); ++a) {
      for (auto b = std::next(a); b != seen.end(); ++b) ++shared[{*a, *b}];
    }
  }
  std::vector<ColmapPair> pairs;
  for (const auto& [ij, count] : shared) {
    const double overlap =
        static_cast<double>(count) / std::min(points[ij.first], points[ij.second]);
    if (count >= o.min_shared_points && overlap >= o.min_overlap && overlap <= o.max_overlap) {
      pairs.push_back({ij.first, ij.second, count});
    }
  }
  return pairs;
}

class ColmapDataset : public PairDataset {
 public:
  ColmapDataset(const DataOptions& options, const std::string& split);
  size_t Size() const override { return pairs_.size(); }
  PairSample Get(size_t index) const override;
  int SamplesPerSubset() const override { return samples_per_subset_; }

 private:
  PairView View(const ColmapImage& image) const;

  std::string image_dir_;
  int samples_per_subset_;
  ColmapModel model_;
  std::vector<ColmapPair> pairs_;
};

ColmapDataset::ColmapDataset(const DataOptions& options, const std::string& split)
    : image_dir_(data::JoinPath(options.root, options.colmap.images)),
      samples_per_subset_(split == "train" ? options.colmap.samples_per_subset : 0) {
  const std::string dir = data::Or(
      options.colmap.model, data::Or(options.index, data::JoinPath(options.root, "sparse/0")));
  model_ = ReadModel(dir);
  for (const auto& [id, camera] : model_.cameras) {
    if (camera.distorted) {
      spdlog::warn("{}: camera {} has lens distortion, which is ignored (only fx, fy, cx, cy)", dir,
                   id);
    }
  }
  const auto all = CovisiblePairs(model_, options.colmap);
  const auto every = static_cast<size_t>(options.colmap.val_every);
  for (size_t k = 0; k < all.size(); ++k) {
    if (split == "test" || (split == "val") == (k % every == 0)) pairs_.push_back(all[k]);
  }
  data::CheckNotEmpty(pairs_.size(), "colmap " + dir, split);
}

PairView ColmapDataset::View(const ColmapImage& image) const {
  const ColmapCamera& camera = model_.cameras.at(image.camera);
  PairView view;
  view.name = image.name;
  view.image_path = data::JoinPath(image_dir_, image.name);
  view.camera.width = camera.width;
  view.camera.height = camera.height;
  view.camera.K = camera.K;
  return view;
}

PairSample ColmapDataset::Get(size_t index) const {
  SRPOSE_CHECK(index < pairs_.size(), "colmap: pair index ", index, " out of range");
  const ColmapPair& p = pairs_[index];
  const ColmapImage& a = model_.images[p.i];
  const ColmapImage& b = model_.images[p.j];
  PairSample sample;
  sample.scene = "colmap";
  sample.id = std::to_string(a.id) + "_" + std::to_string(b.id);
  sample.view0 = View(a);
  sample.view1 = View(b);
  const geometry::Pose T_0to1 = geometry::RelativePose(a.cam_from_world, b.cam_from_world);
  sample.T_0to1.R = T_0to1.R;
  sample.T_0to1.t = T_0to1.t;
  return sample;
}

}  // namespace

std::unique_ptr<PairDataset> MakeColmapDataset(const DataOptions& options,
                                               const std::string& split) {
  return std::make_unique<ColmapDataset>(options, split);
}

}  // namespace srpose
