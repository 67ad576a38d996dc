#include "datasets/collate.h"

#include <torch/torch.h>

#include "srpose/core/error.h"

namespace srpose {

PairFeatures MakePairFeatures(const PairSample& sample, torch::Tensor keypoints0,
                              torch::Tensor descriptors0, torch::Tensor keypoints1,
                              torch::Tensor descriptors1) {
  PairFeatures f;
  f.keypoints0 = std::move(keypoints0);
  f.descriptors0 = std::move(descriptors0);
  f.keypoints1 = std::move(keypoints1);
  f.descriptors1 = std::move(descriptors1);
  f.K0 = sample.view0.K;
  f.K1 = sample.view1.K;
  f.width0 = sample.view0.width;
  f.height0 = sample.view0.height;
  f.width1 = sample.view1.width;
  f.height1 = sample.view1.height;
  f.bbox0 = sample.bbox0;
  f.T_0to1 = sample.T_0to1;
  return f;
}

RegressorPair PairFeatures::ToRegressorPair() const {
  RegressorPair p;
  p.view0 = {keypoints0, descriptors0, K0, width0, height0};
  p.view1 = {keypoints1, descriptors1, K1, width1, height1};
  p.box0 = bbox0;
  return p;
}

PairBatch Collate(const std::vector<PairFeatures>& pairs) {
  std::vector<RegressorPair> inputs;
  std::vector<torch::Tensor> R, t;
  for (const PairFeatures& p : pairs) {
    inputs.push_back(p.ToRegressorPair());
    R.push_back(MatrixTensor(p.T_0to1.R));
    t.push_back(torch::tensor({p.T_0to1.t[0], p.T_0to1.t[1], p.T_0to1.t[2]}, torch::kFloat64)
                    .to(torch::kFloat32));
  }
  PairBatch batch;
  batch.input = MakePoseInput(inputs);
  batch.rotation = torch::stack(R);
  batch.translation = torch::stack(t);
  return batch;
}

}  // namespace srpose
