#include "srpose/train/validator.h"

#include <torch/torch.h>

#include <algorithm>

#include "srpose/geometry/pose_error.h"
#include "srpose/metrics/statistics.h"
#include "srpose/model/pose_input.h"

namespace srpose {

ValidationResult Validate(SRPoseImpl& model, const FeatureSource& val, const ValidationSetup& s,
                          WorkerPool* loader) {
  torch::NoGradGuard no_grad;
  model.eval();
  const size_t n = s.max_pairs > 0 ? std::min(s.max_pairs, val.Size()) : val.Size();
  std::vector<double> pose, rot, t_deg, t_m;
  double loss = 0;
  int batches = 0;
  for (size_t begin = 0; begin < n; begin += static_cast<size_t>(s.batch_size)) {
    std::vector<size_t> indices;
    for (size_t i = begin; i < std::min(n, begin + static_cast<size_t>(s.batch_size)); ++i)
      indices.push_back(i);
    const PairBatch batch = CheckedOnDevice(val.GetBatch(indices, loader), s.checks, s.device);
    PoseOutput out;
    {
      const ScopedAutocast autocast(AutocastState::For(s.precision, s.device.type()));
      out = model.forward(batch.input);
    }
    loss += PoseLoss(out.rotation, out.translation, batch.rotation, batch.translation, s.loss)
                .total.item<double>();
    ++batches;
    const auto predicted = PosesFromTensors(out.rotation, out.translation);
    const auto truth = PosesFromTensors(batch.rotation, batch.translation);
    for (size_t b = 0; b < indices.size(); ++b) {
      const auto e = geometry::PoseErrorA(predicted[b], truth[b]);
      pose.push_back(e.pose_deg());
      rot.push_back(e.rot_deg);
      t_deg.push_back(e.t_deg);
      t_m.push_back(geometry::TranslationDistance(predicted[b], truth[b]));
    }
  }
  model.train();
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
