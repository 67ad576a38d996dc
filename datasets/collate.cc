#include "datasets/collate.h"

#include <torch/torch.h>

#include <algorithm>

#include "srpose/core/error.h"

namespace srpose {

namespace {

torch::Tensor Matrix3(const Eigen::Matrix3d& m) {
  auto t = torch::empty({3, 3}, torch::kFloat64);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) t[r][c] = m(r, c);
  }
  return t.to(torch::kFloat32);
}

void CheckFeatures(const torch::Tensor& kp, const torch::Tensor& desc, size_t pair, int view) {
  SRPOSE_CHECK(kp.defined() && kp.dim() == 2 && kp.size(1) == 2, "collate: pair ", pair,
               " keypoints", view, " must be [M, 2], got ",
               kp.defined() ? kp.sizes() : c10::IntArrayRef{});
  SRPOSE_CHECK(desc.defined() && desc.dim() == 2 && desc.size(0) == kp.size(0), "collate: pair ",
               pair, " descriptors", view, " must be [", kp.size(0), ", D], got ",
               desc.defined() ? desc.sizes() : c10::IntArrayRef{});
}

// Pads [M_i, C] tensors to [B, M, C] with zeros; mask [B, M] marks the real rows.
std::pair<torch::Tensor, torch::Tensor> Pad(const std::vector<torch::Tensor>& parts) {
  int64_t rows = 0;
  for (const auto& p : parts) rows = std::max(rows, p.size(0));
  const int64_t channels = parts[0].size(1);
  const auto batch = static_cast<int64_t>(parts.size());
  auto out = torch::zeros({batch, rows, channels}, torch::kFloat32);
  auto mask = torch::zeros({batch, rows}, torch::kBool);
  for (int64_t b = 0; b < batch; ++b) {
    const int64_t m = parts[b].size(0);
    if (m == 0) continue;
    out[b].narrow(0, 0, m).copy_(parts[b].to(torch::kCPU, torch::kFloat32));
    mask[b].narrow(0, 0, m).fill_(true);
  }
  return {out, mask};
}

}  // namespace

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
  f.R_0to1 = sample.R_0to1;
  f.t_0to1 = sample.t_0to1;
  return f;
}

PairBatch Collate(const std::vector<PairFeatures>& pairs) {
  SRPOSE_CHECK(!pairs.empty(), "collate: empty batch");
  std::vector<torch::Tensor> kp0, kp1, desc0, desc1, K0, K1, size0, size1, box, R, t;
  const bool with_box = pairs[0].bbox0.has_value();
  for (size_t i = 0; i < pairs.size(); ++i) {
    const PairFeatures& p = pairs[i];
    CheckFeatures(p.keypoints0, p.descriptors0, i, 0);
    CheckFeatures(p.keypoints1, p.descriptors1, i, 1);
    const int64_t d = pairs[0].descriptors0.size(1);
    SRPOSE_CHECK(p.descriptors0.size(1) == d && p.descriptors1.size(1) == d, "collate: pair ", i,
                 " has descriptor widths ", p.descriptors0.size(1), " / ", p.descriptors1.size(1),
                 ", the batch has ", d);
    SRPOSE_CHECK(p.bbox0.has_value() == with_box, "collate: pair ", i,
                 with_box ? " has no bbox0" : " has a bbox0", " unlike pair 0");
    kp0.push_back(p.keypoints0);
    kp1.push_back(p.keypoints1);
    desc0.push_back(p.descriptors0);
    desc1.push_back(p.descriptors1);
    K0.push_back(Matrix3(p.K0));
    K1.push_back(Matrix3(p.K1));
    size0.push_back(torch::tensor({static_cast<float>(p.width0), static_cast<float>(p.height0)}));
    size1.push_back(torch::tensor({static_cast<float>(p.width1), static_cast<float>(p.height1)}));
    if (with_box) {
      const auto& b = *p.bbox0;
      box.push_back(torch::tensor({b[0], b[1], b[2], b[3]}, torch::kFloat64).to(torch::kFloat32));
    }
    R.push_back(Matrix3(p.R_0to1));
    t.push_back(torch::tensor({p.t_0to1[0], p.t_0to1[1], p.t_0to1[2]}, torch::kFloat64)
                    .to(torch::kFloat32));
  }
  PairBatch batch;
  std::tie(batch.input.keypoints0, batch.input.mask0) = Pad(kp0);
  std::tie(batch.input.keypoints1, batch.input.mask1) = Pad(kp1);
  batch.input.descriptors0 = Pad(desc0).first;
  batch.input.descriptors1 = Pad(desc1).first;
  batch.input.intrinsics0 = torch::stack(K0);
  batch.input.intrinsics1 = torch::stack(K1);
  batch.input.image_size0 = torch::stack(size0);
  batch.input.image_size1 = torch::stack(size1);
  if (with_box) batch.input.bbox0 = torch::stack(box);
  batch.rotation = torch::stack(R);
  batch.translation = torch::stack(t);
  return batch;
}

}  // namespace srpose
