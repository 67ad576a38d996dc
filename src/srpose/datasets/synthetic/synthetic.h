// The built-in synthetic dataset (`data.name: synthetic`): procedurally textured rooms and
// objects rendered on the fly by a CPU rasteriser, with exact T_0to1, K and depth.
//
// Pair i of split s is a pure function of (options, s, i): the texture bank is drawn from
// (seed, s), room / object / reference sequence from (seed, s, i / pairs_per_scene) and the
// cameras, object motion and photometrics from (seed, s, i). Get() is const and touches no
// shared mutable state, so worker threads may call it concurrently.
//
// Every PairView carries the rendered 8-bit BGR image in `image` (image_path empty) and the
// camera-z depth in `depth` (CV_32F metres). T_0to1 = cam1_from_cam0; for the object task
// T_0to1 = E_1 E_0^-1 with E_i = cam_from_object at view i (one fixed camera, so K0 = K1),
// bbox0 bounds the projection of the whole object (visible or not) in view 0 and
// object_points are its model points (object frame, metres).
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "srpose/datasets/pair.h"
#include "srpose/datasets/synthetic/options.h"

namespace srpose {

namespace synthetic {
class TextureBank;
}

// A rendered pair plus what the PairSample does not carry: the per-pixel masks of the moving
// object (CV_8U, 1 on the object, all zero for the scene and mapfree tasks) and, for the
// object task, the object poses E_i = cam_from_object at view i (T_0to1 = E_1 E_0^-1).
struct SyntheticPair {
  PairSample sample;
  cv::Mat object_mask0, object_mask1;
  geometry::Pose cam_from_object[2];
};

class SyntheticDataset : public PairDataset {
 public:
  // Checks the options; builds the split's texture bank (the only precomputed state).
  SyntheticDataset(const SyntheticOptions& options, const std::string& split);
  ~SyntheticDataset() override;

  size_t Size() const override { return size_; }
  PairSample Get(size_t index) const override { return Render(index).sample; }
  // One subset per room / object / reference image (pairs_per_scene consecutive pairs).
  std::vector<std::pair<size_t, size_t>> Subsets() const override;
  SyntheticPair Render(size_t index) const;

 private:
  SyntheticPair RenderScene(size_t index) const;
  SyntheticPair RenderObject(size_t index) const;
  SyntheticPair RenderMapfree(size_t index) const;

  SyntheticOptions options_;
  std::string split_;
  size_t size_ = 0;
  std::unique_ptr<const synthetic::TextureBank> bank_;
};

std::unique_ptr<PairDataset> MakeSyntheticDataset(const SyntheticOptions& options,
                                                  const std::string& split);

}  // namespace srpose
