#include "srpose/cli/features_io.h"

#include <torch/torch.h>

#include <map>

#include "srpose/core/error.h"
#include "srpose/core/npz.h"

namespace srpose::cli {
namespace {

torch::Tensor Load(const NpzArrays& arrays, const std::string& key, const std::string& path,
                   int64_t unbatched_rank) {
  const NpyArray& array = Member(arrays, key, path);
  SRPOSE_CHECK(array.type == NpyType::kFloat32 || array.type == NpyType::kFloat64, path, ": '", key,
               "' must be float32 or float64, got ", TypeName(array.type));
  auto t = ToTensor(array, path + ":" + key).to(torch::kFloat32);
  SRPOSE_CHECK(t.dim() == unbatched_rank || t.dim() == unbatched_rank + 1, path, ": '", key,
               "' must have ", unbatched_rank, " or ", unbatched_rank + 1, " dimensions, got ",
               array.ShapeString());
  if (t.dim() == unbatched_rank) t = t.unsqueeze(0);
  SRPOSE_CHECK(torch::isfinite(t).all().item<bool>(), path, ": '", key,
               "' contains NaN or infinite values");
  return t;
}

Eigen::Matrix3d ToMatrix(const torch::Tensor& K) {
  const auto k = K.to(torch::kFloat64).contiguous();
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m(r, c) = k[r][c].item<double>();
  }
  return m;
}

// Row b of a batched array, or row 0 when the file gives one for the whole batch.
torch::Tensor Row(const torch::Tensor& t, int64_t b) { return t.size(0) == 1 ? t[0] : t[b]; }

void CheckBatch(const torch::Tensor& t, int64_t batch, const std::string& key,
                const std::string& path) {
  SRPOSE_CHECK(t.size(0) == 1 || t.size(0) == batch, path, ": '", key, "' has ", t.size(0),
               " rows, keypoints0 has ", batch);
}

}  // namespace

std::vector<RegressorPair> ReadFeaturesNpz(const std::string& path) {
  const NpzArrays arrays = ReadNpz(path);
  std::map<std::string, torch::Tensor> t;
  for (const char* key : {"keypoints0", "keypoints1", "descriptors0", "descriptors1"})
    t[key] = Load(arrays, key, path, 2);
  for (const char* key : {"intrinsics0", "intrinsics1"}) t[key] = Load(arrays, key, path, 2);
  for (const char* key : {"bbox0", "image_size0", "image_size1"}) {
    if (arrays.count(key)) t[key] = Load(arrays, key, path, 1);
  }
  const int64_t batch = t["keypoints0"].size(0);
  for (const auto& [key, value] : t) CheckBatch(value, batch, key, path);
  std::vector<RegressorPair> pairs(batch);
  for (int64_t b = 0; b < batch; ++b) {
    for (int v = 0; v < 2; ++v) {
      const std::string i = std::to_string(v);
      RegressorView& view = v == 0 ? pairs[b].view0 : pairs[b].view1;
      view = {Row(t["keypoints" + i], b),
              Row(t["descriptors" + i], b),
              {ToMatrix(Row(t["intrinsics" + i], b))}};
      if (t.count("image_size" + i)) {
        const auto size = Row(t["image_size" + i], b);
        view.camera.width = static_cast<int>(size[0].item<float>());
        view.camera.height = static_cast<int>(size[1].item<float>());
      }
    }
    if (t.count("bbox0")) {
      const auto box = Row(t["bbox0"], b).to(torch::kFloat64);
      pairs[b].box0 = Eigen::Vector4d(box[0].item<double>(), box[1].item<double>(),
                                      box[2].item<double>(), box[3].item<double>());
    }
  }
  return pairs;
}

}  // namespace srpose::cli
