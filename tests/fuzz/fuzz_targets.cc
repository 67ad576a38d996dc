#include "fuzz/fuzz_targets.h"

#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "srpose/core/config.h"
#include "srpose/core/error.h"
#include "srpose/core/npz.h"
#include "srpose/datasets/feature_pairs.h"
#include "srpose/datasets/loaders.h"
#include "srpose/datasets/options.h"
#include "srpose/model/checkpoint.h"

namespace srpose::fuzz {
namespace {

namespace fs = std::filesystem;

std::string Bytes(const uint8_t* data, size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

// One scratch folder per process (libFuzzer runs inputs one after another).
const std::string& Scratch() {
  static const std::string dir = [] {
    std::string pattern = (fs::temp_directory_path() / "srpose_fuzz_XXXXXX").string();
    if (!::mkdtemp(pattern.data())) std::abort();
    return pattern;
  }();
  return dir;
}

void Write(const std::string& path, const std::string& bytes) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
}

// One feature pair file (data.name features): read and every key checked.
void FuzzFeaturePair(const uint8_t* data, size_t size) {
  const std::string path = Scratch() + "/features/pair.npz";
  Write(path, Bytes(data, size));
  ReadFeaturePair(path);
}

void FuzzNpz(const uint8_t* data, size_t size) {
  const std::string bytes = Bytes(data, size);
  const bool npz = size >= 2 && bytes.compare(0, 2, "PK") == 0;
  const NpzArrays arrays =
      npz ? ParseNpz(bytes, "fuzz.npz") : NpzArrays{{"x", ParseNpy(bytes, "fuzz.npy")}};
  for (const auto& [key, array] : arrays) ToTensor(array, key);
}

// The sections whose options live below the CLI (model, data) stand for the whole config.
struct ProbeConfig {
  ModelOptions model;
  DataOptions data;
  template <class V>
  void Visit(V& v) {
    v.Section("model", model);
    v.Section("data", data);
  }
  void Check() const {}
};

// The input is the config file; it may name itself or a sibling as its base.
void FuzzConfig(const uint8_t* data, size_t size) {
  const std::string path = Scratch() + "/config/fuzz.yaml";
  Write(path, Bytes(data, size));
  Write(Scratch() + "/config/base.yaml", "model:\n  n_layers: 2\n");
  ReadConfig<ProbeConfig>(LoadConfigFile(path));
}

void FuzzCheckpoint(const uint8_t* data, size_t size) {
  const std::string path = Scratch() + "/fuzz.ckpt";
  Write(path, Bytes(data, size));
  BuildModel(LoadCheckpoint(path), path);
}

// A dataset layout: fixed companion files, the fuzzed one, and the loader that reads them.
struct Layout {
  std::vector<std::pair<std::string, std::string>> files;  // relative path -> content
  std::string fuzzed;                                      // relative path of the input
  std::string split;
  std::function<std::unique_ptr<PairDataset>(const DataOptions&, const std::string&)> make;
  std::function<void(DataOptions*)> configure = [](DataOptions*) {};
};

void RunLayout(const Layout& layout, const uint8_t* data, size_t size) {
  const std::string root = Scratch() + "/data";
  fs::remove_all(root);
  for (const auto& [path, content] : layout.files) Write(root + "/" + path, content);
  Write(root + "/" + layout.fuzzed, Bytes(data, size));
  DataOptions options;
  options.root = root;
  layout.configure(&options);
  const auto dataset = layout.make(options, layout.split);
  for (size_t i = 0; i < std::min<size_t>(dataset->Size(), 4); ++i) dataset->Get(i);
}

const char* kMapFreeIntrinsics =
    "seq0/frame_00000.jpg 590 591 269.5 359.5 540 720\n"
    "seq1/frame_00001.jpg 590 591 269.5 359.5 540 720\n";
const char* kMapFreePoses =
    "seq0/frame_00000.jpg 1 0 0 0 0 0 0\nseq1/frame_00001.jpg 0.9 0.1 0 0.1 0.5 0 0.1\n";

void FuzzMapFreePoses(const uint8_t* data, size_t size) {
  RunLayout({{{"test/s00000/intrinsics.txt", kMapFreeIntrinsics}},
             "test/s00000/poses.txt",
             "test",
             MakeMapFreeDataset},
            data, size);
}

void FuzzMapFreeIntrinsics(const uint8_t* data, size_t size) {
  RunLayout({{{"test/s00000/poses.txt", kMapFreePoses}},
             "test/s00000/intrinsics.txt",
             "test",
             MakeMapFreeDataset},
            data, size);
}

// Both COLMAP readers: two images seeing two shared points, so the pairing runs too.
void ColmapPairing(DataOptions* o) {
  o->colmap.min_overlap = 0;
  o->colmap.max_overlap = 1;
  o->colmap.min_shared_points = 1;
}

// The first byte picks the fuzzed file, the other two stay valid.
void RunColmap(const std::vector<std::pair<std::string, std::string>>& files, const uint8_t* data,
               size_t size) {
  if (size == 0) return;
  const size_t which = data[0] % files.size();
  std::vector<std::pair<std::string, std::string>> fixed;
  for (size_t i = 0; i < files.size(); ++i) {
    if (i != which) fixed.push_back(files[i]);
  }
  RunLayout({fixed, files[which].first, "test", MakeColmapDataset, ColmapPairing}, data + 1,
            size - 1);
}

void FuzzColmapText(const uint8_t* data, size_t size) {
  RunColmap(
      {{"sparse/0/cameras.txt", "# comment\n1 PINHOLE 640 480 500 500 320 240\n"},
       {"sparse/0/images.txt",
        "1 1 0 0 0 0 0 0 1 a.png\n10 10 1\n2 0.9 0.1 0 0 1 0 0 1 b.png\n12 10 1\n"},
       {"sparse/0/points3D.txt", "1 0 0 5 255 255 255 0.1 1 0 2 0\n2 1 0 5 0 0 0 0.1 1 1 2 1\n"}},
      data, size);
}

template <class T>
void Put(std::string* out, T value) {
  out->append(reinterpret_cast<const char*>(&value), sizeof(T));
}

}  // namespace

// cameras.bin, images.bin and points3D.bin of the same model as FuzzColmapText.
std::vector<std::string> ColmapBinaryModel() {
  std::string cameras, images, points;
  Put<uint64_t>(&cameras, 1);
  Put<int32_t>(&cameras, 1);  // id
  Put<int32_t>(&cameras, 1);  // PINHOLE
  Put<uint64_t>(&cameras, 640);
  Put<uint64_t>(&cameras, 480);
  for (double p : {500.0, 500.0, 320.0, 240.0}) Put(&cameras, p);
  Put<uint64_t>(&images, 2);
  for (int32_t id : {1, 2}) {
    Put(&images, id);
    for (double v : {1.0, 0.0, 0.0, 0.0, id - 1.0, 0.0, 0.0}) Put(&images, v);
    Put<int32_t>(&images, 1);
    images += id == 1 ? std::string("a.png", 6) : std::string("b.png", 6);
    Put<uint64_t>(&images, 0);
  }
  Put<uint64_t>(&points, 2);
  for (uint64_t id : {1, 2}) {
    Put(&points, id);
    for (double x : {0.0, 0.0, 5.0}) Put(&points, x);
    points += std::string(3, '\0');
    Put(&points, 0.1);
    Put<uint64_t>(&points, 2);
    for (int32_t image : {1, 2}) Put(&points, image), Put<int32_t>(&points, 0);
  }
  return {cameras, images, points};
}

namespace {

void FuzzColmapBinary(const uint8_t* data, size_t size) {
  const auto model = ColmapBinaryModel();
  RunColmap({{"sparse/0/cameras.bin", model[0]},
             {"sparse/0/images.bin", model[1]},
             {"sparse/0/points3D.bin", model[2]}},
            data, size);
}

// A 4x4 PNG: the loaders read image sizes from the headers.
const std::string& TinyPng() {
  static const std::string png = [] {
    std::vector<uchar> bytes;
    cv::imencode(".png", cv::Mat(4, 4, CV_8UC3, cv::Scalar::all(0)), bytes);
    return std::string(bytes.begin(), bytes.end());
  }();
  return png;
}

void FuzzScanNetNpz(const uint8_t* data, size_t size) {
  // intrinsics.npz and the pair npz share a reader; the first byte picks which is fuzzed.
  if (size == 0) return;
  NpzArrays intrinsics;
  NpyArray K;
  K.type = NpyType::kFloat64;
  K.shape = {3, 3};
  const double k[9] = {577, 0, 319, 0, 578, 239, 0, 0, 1};
  K.data.assign(reinterpret_cast<const uint8_t*>(k), reinterpret_cast<const uint8_t*>(k + 9));
  intrinsics["scene0707_00"] = K;
  std::vector<std::pair<std::string, std::string>> files = {
      {"scannet_test_1500/scannet_test.txt", "test.npz\n"},
      {"scannet_test_1500/intrinsics.npz", SerializeNpz(intrinsics, false)}};
  const std::string fuzzed =
      data[0] % 2 ? "scannet_test_1500/intrinsics.npz" : "scannet_test_1500/test.npz";
  if (data[0] % 2) files.pop_back();
  for (const char* frame : {"15", "30", "45", "90"}) {
    files.emplace_back(std::string("test/scene0707_00/color/") + frame + ".jpg", TinyPng());
    files.emplace_back(std::string("test/scene0707_00/pose/") + frame + ".txt",
                       "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
  }
  RunLayout({files, fuzzed, "test", MakeScanNetDataset}, data + 1, size - 1);
}

void FuzzMegaDepthJson(const uint8_t* data, size_t size) {
  RunLayout({{{"megadepth_test_1500_scene_info/megadepth_test_1500.txt", "0015_0.1_0.3\n"},
              {"test/Undistorted_SfM/0015/images/a.jpg", TinyPng()},
              {"test/Undistorted_SfM/0015/images/b.jpg", TinyPng()}},
             "megadepth_test_1500_scene_info/0015_0.1_0.3.json",
             "test",
             MakeMegaDepthDataset},
            data, size);
}

void FuzzMatterportJson(const uint8_t* data, size_t size) {
  RunLayout({{}, "mp3d_planercnn_json/cached_set_test.json", "test", MakeMatterportDataset}, data,
            size);
}

void FuzzHO3DJson(const uint8_t* data, size_t size) {
  RunLayout({{{"models/obj/points.xyz", "0 0 0\n0.1 0 0\n0 0.1 0\n"}},
             "ho3d_test_3000/ho3d_test.json",
             "test",
             MakeHO3DDataset},
            data, size);
}

void FuzzLinemodJson(const uint8_t* data, size_t size) {
  RunLayout({{{"models_eval/obj_000001.ply",
               "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float "
               "y\nproperty float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n"}},
             "linemod_test_1500/linemod_test.json",
             "test",
             MakeLinemodDataset},
            data, size);
}

}  // namespace

const std::map<std::string, Entry>& Targets() {
  static const std::map<std::string, Entry> targets = {
      {"npz", FuzzNpz},
      {"feature_pair", FuzzFeaturePair},
      {"config", FuzzConfig},
      {"checkpoint", FuzzCheckpoint},
      {"mapfree_poses", FuzzMapFreePoses},
      {"mapfree_intrinsics", FuzzMapFreeIntrinsics},
      {"colmap_text", FuzzColmapText},
      {"colmap_binary", FuzzColmapBinary},
      {"scannet_npz", FuzzScanNetNpz},
      {"megadepth_json", FuzzMegaDepthJson},
      {"matterport_json", FuzzMatterportJson},
      {"ho3d_json", FuzzHO3DJson},
      {"linemod_json", FuzzLinemodJson},
  };
  return targets;
}

bool Accepts(Entry entry, const uint8_t* data, size_t size) {
  try {
    entry(data, size);
    return true;
  } catch (const Error&) {
    return false;
  }
}

}  // namespace srpose::fuzz
