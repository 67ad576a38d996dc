#include "srpose/train/collate.h"

#include <torch/torch.h>

#include <tuple>

namespace srpose {

RegressorPair ToRegressorPair(const PairFeatures& pair) {
  RegressorPair p;
  p.view0 = {pair.keypoints0, pair.descriptors0, pair.camera0};
  p.view1 = {pair.keypoints1, pair.descriptors1, pair.camera1};
  p.box0 = pair.bbox0;
  return p;
}

std::pair<torch::Tensor, torch::Tensor> PoseTensors(const std::vector<geometry::Pose>& poses) {
  std::vector<torch::Tensor> R, t;
  for (const geometry::Pose& T : poses) {
    R.push_back(MatrixTensor(T.R));
    t.push_back(torch::tensor({T.t[0], T.t[1], T.t[2]}, torch::kFloat64).to(torch::kFloat32));
  }
  return {torch::stack(R), torch::stack(t)};
}

PairBatch Collate(const std::vector<PairFeatures>& pairs) {
  std::vector<RegressorPair> inputs;
  std::vector<geometry::Pose> truth;
  for (const PairFeatures& p : pairs) {
    inputs.push_back(ToRegressorPair(p));
    truth.push_back(p.T_0to1);
  }
  PairBatch batch;
  batch.input = MakePoseInput(inputs);
  std::tie(batch.rotation, batch.translation) = PoseTensors(truth);
  return batch;
}

}  // namespace srpose
