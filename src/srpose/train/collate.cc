#include "srpose/train/collate.h"

#include <torch/torch.h>

namespace srpose {

RegressorPair ToRegressorPair(const PairFeatures& pair) {
  RegressorPair p;
  p.view0 = {pair.keypoints0, pair.descriptors0, pair.camera0};
  p.view1 = {pair.keypoints1, pair.descriptors1, pair.camera1};
  p.box0 = pair.bbox0;
  return p;
}

PairBatch Collate(const std::vector<PairFeatures>& pairs) {
  std::vector<RegressorPair> inputs;
  std::vector<torch::Tensor> R, t;
  for (const PairFeatures& p : pairs) {
    inputs.push_back(ToRegressorPair(p));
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
