#include "srpose/model/regressor.h"

#include <torch/cuda.h>
#include <torch/torch.h>

#include <chrono>
#include <utility>

namespace srpose {

Regressor::Regressor(SRPose model, Precision precision)
    : model_(std::move(model)), precision_(precision) {}

Regression Regressor::Run(const std::vector<RegressorPair>& pairs, bool attention) const {
  const torch::Device device = model_->parameters().front().device();
  const PoseInput in = MakePoseInput(pairs, device);
  torch::NoGradGuard no_grad;
  const auto start = std::chrono::steady_clock::now();
  const PoseOutput out = ForwardAt(*model_.ptr(), in, precision_);
  if (device.is_cuda()) torch::cuda::synchronize(device.index());
  Regression r;
  r.regress_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  const std::vector<geometry::Pose> poses = PosesFromTensors(out.rotation, out.translation);
  PoseOutput traced;
  if (attention) traced = ForwardAt(*model_.ptr(), in, precision_, /*want_attention=*/true);
  for (size_t b = 0; b < poses.size(); ++b) {
    RegressedPose p;
    p.T_0to1 = poses[b];
    const torch::Tensor used = out.index0[b].masked_select(out.valid0[b]).cpu().contiguous();
    p.used0.assign(used.data_ptr<int64_t>(), used.data_ptr<int64_t>() + used.numel());
    if (attention) {
      const torch::Tensor rows = traced.valid0[b].nonzero().flatten();
      const int64_t keys = pairs[b].view1.keypoints.size(0);  // without the batch's padding
      p.attention01 = traced.cross_attention01[b]
                          .index_select(0, rows)
                          .narrow(1, 0, keys)
                          .to(torch::kCPU, torch::kFloat32);
    }
    r.poses.push_back(std::move(p));
  }
  return r;
}

}  // namespace srpose
