#include "srpose/datasets/synthetic/synthetic.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "srpose/core/error.h"
#include "srpose/datasets/synthetic/random.h"
#include "srpose/datasets/synthetic/scene.h"
#include "srpose/datasets/synthetic/texture.h"

namespace srpose {
namespace {

namespace sy = synthetic;

// Room size ranges of the scene and mapfree tasks (metres).
const Eigen::Vector3d kRoomMin(4.0, 4.0, 2.6);
const Eigen::Vector3d kRoomMax(8.0, 8.0, 3.5);

PairView MakeView(const sy::PinholeCamera& camera, sy::RenderedView* rendered) {
  PairView view;
  view.image = rendered->image;
  view.depth = rendered->depth;
  view.camera = camera;  // its intrinsics and size, not its pose
  return view;
}

sy::RenderStyle ViewStyle(const sy::RenderStyle& light, const SyntheticOptions& options,
                          sy::Rng& rng) {
  sy::RenderStyle style = light;
  style.gain = rng.Uniform(1 - options.exposure_jitter, 1 + options.exposure_jitter);
  style.noise_sigma = options.noise_sigma;
  style.noise_seed = rng.engine()();
  return style;
}

std::string Name(const char* prefix, size_t number, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%s%0*zu", prefix, digits, number);
  return buffer;
}

// Inclusive pixel box of the projected points, clamped to the image.
Eigen::Vector4d ProjectedBox(const std::vector<Eigen::Vector3d>& points,
                             const geometry::Pose& cam_from_object,
                             const sy::PinholeCamera& camera) {
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  for (const auto& p : points) {
    const Eigen::Vector3d x = camera.K * cam_from_object(p);
    const double u = x.x() / x.z(), v = x.y() / x.z();
    x0 = std::min(x0, u), y0 = std::min(y0, v), x1 = std::max(x1, u), y1 = std::max(y1, v);
  }
  const double w = camera.width - 1, h = camera.height - 1;
  return {std::clamp(std::floor(x0), 0.0, w), std::clamp(std::floor(y0), 0.0, h),
          std::clamp(std::ceil(x1), 0.0, w), std::clamp(std::ceil(y1), 0.0, h)};
}

}  // namespace

SyntheticDataset::SyntheticDataset(const SyntheticOptions& options, const std::string& split)
    : options_(options), split_(split) {
  options_.Check();
  size_ = static_cast<size_t>(options_.PairsInSplit(split));
  bank_ = std::make_unique<sy::TextureBank>(
      options_.texture_bank, options_.texture_size, options_.texture_detail,
      sy::StreamSeed(options_.seed, split_, 0, sy::Stream::kTextures));
}

SyntheticDataset::~SyntheticDataset() = default;

std::vector<std::pair<size_t, size_t>> SyntheticDataset::Subsets() const {
  std::vector<std::pair<size_t, size_t>> subsets;
  const size_t step = options_.pairs_per_scene;
  for (size_t begin = 0; begin < size_; begin += step)
    subsets.emplace_back(begin, std::min(size_, begin + step));
  return subsets;
}

SyntheticPair SyntheticDataset::Render(size_t index) const {
  SRPOSE_CHECK(index < size_, "synthetic ", split_, ": pair index ", index, " out of range (",
               size_, " pairs)");
  if (options_.task == "object") return RenderObject(index);
  if (options_.task == "mapfree") return RenderMapfree(index);
  return RenderScene(index);
}

SyntheticPair SyntheticDataset::RenderScene(size_t index) const {
  const size_t scene = index / options_.pairs_per_scene;
  sy::Rng scene_rng(sy::StreamSeed(options_.seed, split_, scene, sy::Stream::kScene));
  const sy::Room room = sy::MakeRoom(options_.room_boxes, options_.room_cylinders, kRoomMin,
                                     kRoomMax, *bank_, scene_rng);
  sy::Rng pair_rng(sy::StreamSeed(options_.seed, split_, index, sy::Stream::kPair));
  sy::PinholeCamera camera[2];
  sy::SampleScenePair(room, options_, pair_rng, &camera[0], &camera[1]);
  sy::Rng photo(sy::StreamSeed(options_.seed, split_, index, sy::Stream::kPhotometric));
  SyntheticPair out;
  PairSample& s = out.sample;
  s.scene = Name("room", scene, 5);
  s.id = s.scene + "/" + Name("", index % options_.pairs_per_scene, 4);
  for (int v = 0; v < 2; ++v) {
    sy::RenderedView r =
        sy::Render(room.mesh, camera[v], *bank_, ViewStyle(room.style, options_, photo));
    (v == 0 ? s.view0 : s.view1) = MakeView(camera[v], &r);
    (v == 0 ? out.object_mask0 : out.object_mask1) = r.object_mask;
  }
  s.T_0to1 = geometry::RelativePose(camera[0].cam_from_world, camera[1].cam_from_world);
  return out;
}

SyntheticPair SyntheticDataset::RenderMapfree(size_t index) const {
  const size_t scene = index / options_.pairs_per_scene;
  const size_t query = index % options_.pairs_per_scene;
  sy::Rng scene_rng(sy::StreamSeed(options_.seed, split_, scene, sy::Stream::kScene));
  const sy::Room room = sy::MakeRoom(options_.room_boxes, options_.room_cylinders, kRoomMin,
                                     kRoomMax, *bank_, scene_rng);
  sy::PinholeCamera reference;
  std::vector<sy::PinholeCamera> queries;
  sy::SampleQuerySequence(room, options_, options_.pairs_per_scene, scene_rng, &reference,
                          &queries);
  // The reference looks the same in every pair of the scene: its photometric stream is the
  // scene's, the query's is the pair's.
  sy::Rng reference_photo(
      sy::StreamSeed(options_.seed, split_ + "/reference", scene, sy::Stream::kPhotometric));
  sy::Rng query_photo(sy::StreamSeed(options_.seed, split_, index, sy::Stream::kPhotometric));
  sy::RenderedView r0 =
      sy::Render(room.mesh, reference, *bank_, ViewStyle(room.style, options_, reference_photo));
  sy::RenderedView r1 =
      sy::Render(room.mesh, queries[query], *bank_, ViewStyle(room.style, options_, query_photo));
  SyntheticPair out;
  PairSample& s = out.sample;
  s.scene = Name("mapfree", scene, 5);
  s.id = s.scene + "/" + Name("query", query, 4);
  s.view0 = MakeView(reference, &r0);
  s.view1 = MakeView(queries[query], &r1);
  out.object_mask0 = r0.object_mask;
  out.object_mask1 = r1.object_mask;
  s.T_0to1 = geometry::RelativePose(reference.cam_from_world, queries[query].cam_from_world);
  return out;
}

SyntheticPair SyntheticDataset::RenderObject(size_t index) const {
  const size_t scene_index = index / options_.pairs_per_scene;
  sy::Rng scene_rng(sy::StreamSeed(options_.seed, split_, scene_index, sy::Stream::kScene));
  const sy::ObjectScene scene = sy::MakeObjectScene(options_, *bank_, scene_rng);
  sy::Rng pair_rng(sy::StreamSeed(options_.seed, split_, index, sy::Stream::kPair));
  const sy::ObjectMotion motion = sy::SampleObjectMotion(scene, options_, pair_rng);
  sy::Rng photo(sy::StreamSeed(options_.seed, split_, index, sy::Stream::kPhotometric));
  const sy::PinholeCamera& camera = scene.camera;
  SyntheticPair out;
  PairSample& s = out.sample;
  s.scene = Name("object", scene_index, 5);
  s.id = s.scene + "/" + Name("", index % options_.pairs_per_scene, 4);
  for (int v = 0; v < 2; ++v) {
    out.cam_from_object[v] = camera.cam_from_world * geometry::Pose{motion.R_world_from_object[v],
                                                                    motion.t_world_from_object[v]};
    sy::Mesh mesh = scene.room.mesh;
    mesh.Append(
        scene.object.Transformed(motion.R_world_from_object[v], motion.t_world_from_object[v]));
    sy::RenderedView r =
        sy::Render(mesh, camera, *bank_, ViewStyle(scene.room.style, options_, photo));
    (v == 0 ? s.view0 : s.view1) = MakeView(camera, &r);
    (v == 0 ? out.object_mask0 : out.object_mask1) = r.object_mask;
  }
  s.T_0to1 = geometry::RelativePose(out.cam_from_object[0], out.cam_from_object[1]);
  std::vector<Eigen::Vector3d> extent = scene.hull_points;
  extent.insert(extent.end(), scene.model_points.begin(), scene.model_points.end());
  s.bbox0 = ProjectedBox(extent, out.cam_from_object[0], camera);
  s.object_points = scene.model_points;
  return out;
}

std::unique_ptr<PairDataset> MakeSyntheticDataset(const SyntheticOptions& options,
                                                  const std::string& split) {
  return std::make_unique<SyntheticDataset>(options, split);
}

}  // namespace srpose
