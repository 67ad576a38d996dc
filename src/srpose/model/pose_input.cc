#include "srpose/model/pose_input.h"

#include <torch/torch.h>

#include <algorithm>

#include "srpose/core/error.h"

namespace srpose {
namespace {

// `width`: the descriptor width of this view in pair 0 (-1: unknown), which padding needs
// in every pair; the model checks the widths against its own.
void CheckView(const RegressorView& v, size_t pair, int view, int64_t width) {
  const auto& kp = v.keypoints;
  const auto& desc = v.descriptors;
  SRPOSE_CHECK(kp.defined() && kp.dim() == 2 && kp.size(1) == 2, "pair ", pair, " keypoints", view,
               " must be [M, 2], got ", kp.defined() ? kp.sizes() : c10::IntArrayRef{});
  SRPOSE_CHECK(desc.defined() && desc.dim() == 2 && desc.size(0) == kp.size(0), "pair ", pair,
               " descriptors", view, " must be [", kp.size(0), ", D], got ",
               desc.defined() ? desc.sizes() : c10::IntArrayRef{});
  SRPOSE_CHECK(width < 0 || desc.size(1) == width, "pair ", pair, " has ", desc.size(1),
               "-d descriptors", view, ", pair 0 has ", width);
}

// Stacks [M_i, C] tensors into [B, M, C], zero-padded, on the device the parts live on (a
// trainable detector's descriptors stay on the GPU, and so do their gradients); the mask
// [B, M] marks real rows.
std::pair<torch::Tensor, torch::Tensor> Pad(const std::vector<torch::Tensor>& parts) {
  int64_t rows = 0;
  for (const auto& p : parts) rows = std::max(rows, p.size(0));
  const auto batch = static_cast<int64_t>(parts.size());
  const auto on = torch::TensorOptions().device(parts[0].device());
  auto out = torch::zeros({batch, rows, parts[0].size(1)}, on.dtype(torch::kFloat32));
  auto mask = torch::zeros({batch, rows}, on.dtype(torch::kBool));
  for (int64_t b = 0; b < batch; ++b) {
    const int64_t m = parts[b].size(0);
    if (m == 0) continue;
    out[b].narrow(0, 0, m).copy_(parts[b].to(parts[0].device(), torch::kFloat32));
    mask[b].narrow(0, 0, m).fill_(true);
  }
  return {out, mask};
}

torch::Tensor SizeTensor(const geometry::Camera& c) {
  return torch::tensor({static_cast<float>(c.width), static_cast<float>(c.height)});
}

bool SizeKnown(const geometry::Camera& c) { return c.width > 0 && c.height > 0; }

torch::Tensor BoxTensor(const Eigen::Vector4d& b) {
  return torch::tensor({b[0], b[1], b[2], b[3]}, torch::kFloat64).to(torch::kFloat32);
}

}  // namespace

torch::Tensor MatrixTensor(const Eigen::Matrix3d& m) {
  auto t = torch::empty({3, 3}, torch::kFloat64);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) t[r][c] = m(r, c);
  }
  return t.to(torch::kFloat32);
}

std::vector<geometry::Pose> PosesFromTensors(const torch::Tensor& rotation,
                                             const torch::Tensor& translation) {
  SRPOSE_CHECK(rotation.dim() == 3 && rotation.size(1) == 3 && rotation.size(2) == 3 &&
                   translation.dim() == 2 && translation.size(0) == rotation.size(0) &&
                   translation.size(1) == 3,
               "poses: expected rotation [B, 3, 3] and translation [B, 3], got ", rotation.sizes(),
               " and ", translation.sizes());
  const auto R = rotation.to(torch::kCPU, torch::kFloat64).contiguous();
  const auto t = translation.to(torch::kCPU, torch::kFloat64).contiguous();
  std::vector<geometry::Pose> poses(R.size(0));
  for (size_t b = 0; b < poses.size(); ++b) {
    // Row-major [3, 3] into Eigen's column-major matrix.
    poses[b].R = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(
        R.data_ptr<double>() + 9 * b);
    poses[b].t = Eigen::Map<const Eigen::Vector3d>(t.data_ptr<double>() + 3 * b);
  }
  return poses;
}

PoseInput MakePoseInput(const std::vector<RegressorPair>& pairs, torch::Device device) {
  SRPOSE_CHECK(!pairs.empty(), "pose input: empty batch");
  const auto width = [](const RegressorView& v) {
    return v.descriptors.defined() && v.descriptors.dim() == 2 ? v.descriptors.size(1) : -1;
  };
  const int64_t width0 = width(pairs[0].view0), width1 = width(pairs[0].view1);
  const bool with_box = pairs[0].box0.has_value();
  bool sizes_known = true;
  std::vector<torch::Tensor> kp0, kp1, desc0, desc1, K0, K1, size0, size1, box;
  for (size_t i = 0; i < pairs.size(); ++i) {
    const RegressorPair& p = pairs[i];
    CheckView(p.view0, i, 0, width0);
    CheckView(p.view1, i, 1, width1);
    SRPOSE_CHECK(p.box0.has_value() == with_box, "pair ", i,
                 with_box ? " has no bbox0" : " has a bbox0", " unlike pair 0");
    kp0.push_back(p.view0.keypoints), kp1.push_back(p.view1.keypoints);
    desc0.push_back(p.view0.descriptors), desc1.push_back(p.view1.descriptors);
    const geometry::Camera &c0 = p.view0.camera, &c1 = p.view1.camera;
    K0.push_back(MatrixTensor(c0.K)), K1.push_back(MatrixTensor(c1.K));
    size0.push_back(SizeTensor(c0)), size1.push_back(SizeTensor(c1));
    sizes_known = sizes_known && SizeKnown(c0) && SizeKnown(c1);
    if (with_box) box.push_back(BoxTensor(*p.box0));
  }
  PoseInput in;
  std::tie(in.keypoints0, in.mask0) = Pad(kp0);
  std::tie(in.keypoints1, in.mask1) = Pad(kp1);
  in.descriptors0 = Pad(desc0).first;
  in.descriptors1 = Pad(desc1).first;
  if (pairs.size() == 1) in.mask0 = in.mask1 = torch::Tensor();
  in.intrinsics0 = torch::stack(K0);
  in.intrinsics1 = torch::stack(K1);
  if (sizes_known) in.image_size0 = torch::stack(size0), in.image_size1 = torch::stack(size1);
  if (with_box) in.bbox0 = torch::stack(box);
  for (torch::Tensor* t : PoseInputTensors(in)) {
    if (t->defined()) *t = t->to(device);
  }
  return in;
}

// Eleven tensors and the `checked` flag (padded to a tensor's alignment): a new field
// stops the build here until it joins the list below.
static_assert(sizeof(PoseInput) == 11 * sizeof(torch::Tensor) + alignof(torch::Tensor),
              "PoseInput changed: list its tensors in PoseInputTensors");

std::vector<torch::Tensor*> PoseInputTensors(PoseInput& in) {
  return {&in.keypoints0,  &in.keypoints1,  &in.descriptors0, &in.descriptors1,
          &in.intrinsics0, &in.intrinsics1, &in.mask0,        &in.mask1,
          &in.image_size0, &in.image_size1, &in.bbox0};
}

}  // namespace srpose
