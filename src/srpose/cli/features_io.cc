#include "srpose/cli/features_io.h"

#include <torch/torch.h>

#include "srpose/core/error.h"
#include "srpose/core/npz.h"

namespace srpose::cli {
namespace {

torch::Tensor Load(const NpzArrays& arrays, const std::string& key, const std::string& path,
                   int64_t unbatched_rank) {
  const NpyArray& array = Member(arrays, key, path);
  SRPOSE_CHECK(array.type == NpyType::kFloat32 || array.type == NpyType::kFloat64, path, ": '",
               key, "' must be float32 or float64, got ", TypeName(array.type));
  auto t = ToTensor(array, path + ":" + key).to(torch::kFloat32);
  SRPOSE_CHECK(t.dim() == unbatched_rank || t.dim() == unbatched_rank + 1, path, ": '", key,
               "' must have ", unbatched_rank, " or ", unbatched_rank + 1, " dimensions, got ",
               array.ShapeString());
  if (t.dim() == unbatched_rank) t = t.unsqueeze(0);
  SRPOSE_CHECK(torch::isfinite(t).all().item<bool>(), path, ": '", key,
               "' contains NaN or infinite values");
  return t;
}

}  // namespace

PoseInput ReadFeaturesNpz(const std::string& path) {
  const NpzArrays arrays = ReadNpz(path);
  PoseInput in;
  in.keypoints0 = Load(arrays, "keypoints0", path, 2);
  in.keypoints1 = Load(arrays, "keypoints1", path, 2);
  in.descriptors0 = Load(arrays, "descriptors0", path, 2);
  in.descriptors1 = Load(arrays, "descriptors1", path, 2);
  in.intrinsics0 = Load(arrays, "intrinsics0", path, 2);
  in.intrinsics1 = Load(arrays, "intrinsics1", path, 2);
  if (arrays.count("bbox0")) in.bbox0 = Load(arrays, "bbox0", path, 1);
  const int64_t B = in.keypoints0.size(0);
  for (auto* t : {&in.intrinsics0, &in.intrinsics1}) {
    if (t->size(0) == 1 && B > 1) *t = t->expand({B, 3, 3}).contiguous();
  }
  return in;
}

}  // namespace srpose::cli
