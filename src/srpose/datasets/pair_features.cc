#include "srpose/datasets/pair_features.h"

#include <utility>

namespace srpose {

PairFeatures MakePairFeatures(const PairSample& sample, torch::Tensor keypoints0,
                              torch::Tensor descriptors0, torch::Tensor keypoints1,
                              torch::Tensor descriptors1) {
  PairFeatures f;
  f.keypoints0 = std::move(keypoints0);
  f.descriptors0 = std::move(descriptors0);
  f.keypoints1 = std::move(keypoints1);
  f.descriptors1 = std::move(descriptors1);
  f.camera0 = sample.view0.camera;
  f.camera1 = sample.view1.camera;
  f.bbox0 = sample.bbox0;
  f.T_0to1 = sample.T_0to1;
  return f;
}

}  // namespace srpose
