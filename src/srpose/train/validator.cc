#include "srpose/train/validator.h"

#include <torch/torch.h>

#include <algorithm>
#include <utility>
#include <vector>

#include "srpose/geometry/pose_error.h"
#include "srpose/metrics/statistics.h"
#include "srpose/model/pose_input.h"
#include "srpose/model/regressor.h"
#include "srpose/train/collate.h"

namespace srpose {

ValidationResult Validate(SRPose model, const FeatureSource& val, const ValidationSetup& s,
                          WorkerPool* loader) {
  model->eval();
  const Regressor regressor(model, s.precision);
  const size_t n = s.max_pairs > 0 ? std::min(s.max_pairs, val.Size()) : val.Size();
  std::vector<double> pose, rot, t_deg, t_m;
  double loss = 0;
  int batches = 0;
  for (size_t begin = 0; begin < n; begin += static_cast<size_t>(s.batch_size)) {
    std::vector<size_t> indices;
    for (size_t i = begin; i < std::min(n, begin + static_cast<size_t>(s.batch_size)); ++i)
      indices.push_back(i);
    std::vector<RegressorPair> inputs;
    std::vector<geometry::Pose> predicted, truth;
    for (const PairFeatures& p : val.GetBatch(indices, loader)) {
      inputs.push_back(ToRegressorPair(p));
      truth.push_back(geometry::RoundedToFloat32(p.T_0to1));
    }
    for (const RegressedPose& p : regressor.Run(inputs).poses) predicted.push_back(p.T_0to1);
    const auto [R, t] = PoseTensors(predicted);
    const auto [R_gt, t_gt] = PoseTensors(truth);
    loss += PoseLoss(R, t, R_gt, t_gt, s.loss).total.item<double>();
    ++batches;
    for (size_t b = 0; b < predicted.size(); ++b) {
      const auto e = geometry::PoseErrorA(predicted[b], truth[b]);
      pose.push_back(e.pose_deg());
      rot.push_back(e.rot_deg);
      t_deg.push_back(e.t_deg);
      t_m.push_back(geometry::TranslationDistance(predicted[b], truth[b]));
    }
  }
  model->train();
  ValidationResult r;
  r.pairs = n;
  r.loss = loss / std::max(1, batches);
  const auto aucs = metrics::PoseAucs(pose, {5, 10, 20});
  r.auc5 = aucs[0];
  r.auc10 = aucs[1];
  r.auc20 = aucs[2];
  r.median_rot_deg = metrics::LowerMedian(rot);
  r.median_t_deg = metrics::LowerMedian(t_deg);
  r.median_t_m = metrics::LowerMedian(t_m);
  return r;
}

}  // namespace srpose
