// Parity with the released implementation: tests/data/parity_small.ckpt converted by our
// script and run in C++ reproduces tests/data/parity_small_io.npz.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <cstdio>

#include "srpose/core/npz.h"
#include "srpose/core/precision.h"
#include "srpose/model/checkpoint.h"
#include "testing/testing.h"

namespace srpose {
namespace {

torch::Tensor Load(const NpzArrays& z, const std::string& key) {
  return ToTensor(Member(z, key, "parity_small_io.npz"), key);
}

// The released checkpoint converted by our script, and the released run's inputs.
struct ParityRun {
  Checkpoint checkpoint;
  SRPose model{nullptr};
  NpzArrays io;
  PoseInput input;
};

ParityRun LoadParityRun(const std::string& converted) {
  std::string out;
  EXPECT_EQ(testing::ConvertParityCheckpoint(converted, &out), 0) << out;
  ParityRun r;
  r.checkpoint = LoadCheckpoint(converted);
  r.model = BuildModel(r.checkpoint, converted);
  r.model->eval();
  r.io = ReadNpz(testing::DataPath("parity_small_io.npz"));
  r.input.keypoints0 = Load(r.io, "keypoints0");
  r.input.keypoints1 = Load(r.io, "keypoints1");
  r.input.descriptors0 = Load(r.io, "descriptors0");
  r.input.descriptors1 = Load(r.io, "descriptors1");
  r.input.intrinsics0 = Load(r.io, "intrinsics0");
  r.input.intrinsics1 = Load(r.io, "intrinsics1");
  return r;
}

TEST(Parity, ConvertedReleasedCheckpointReproducesReleasedOutputs) {
  ParityRun r = LoadParityRun(testing::TempDir() + "/parity.ckpt");
  EXPECT_EQ(r.checkpoint.model.n_layers, 2);
  EXPECT_EQ(r.checkpoint.model.num_heads, 4);
  EXPECT_EQ(r.checkpoint.model.descriptor_dim, 256);
  EXPECT_EQ(r.checkpoint.features, "superpoint");
  EXPECT_EQ(r.checkpoint.extractor_state.size(), 24u);
  torch::NoGradGuard no_grad;
  const PoseOutput pose = r.model->forward(r.input);
  EXPECT_LT(testing::MaxAbsDiff(pose.rotation, Load(r.io, "rotation")), 1e-4);
  EXPECT_LT(testing::MaxAbsDiff(pose.translation, Load(r.io, "translation")), 1e-4);
}

// bf16 autocast (trainer.precision / --precision bf16) against the released fp32 outputs:
// the rotation angle between the two and the translation difference, printed, within
// about twice what this fixture measured (0.23 deg; 3.3e-4 for a translation of norm 0.18).
TEST(Parity, Bf16ForwardStaysWithinItsToleranceOfTheReleasedFp32) {
  SRPOSE_BF16_OR_SKIP(CheckPrecision(Precision::kBf16, torch::kCPU, "precision"));
  ParityRun r = LoadParityRun(testing::TempDir() + "/parity.ckpt");
  torch::NoGradGuard no_grad;
  PoseOutput pose;
  {
    const ScopedAutocast bf16(AutocastState::For(Precision::kBf16, at::kCPU));
    pose = r.model->forward(r.input);
  }
  const auto R = Load(r.io, "rotation"), t = Load(r.io, "translation");
  const auto relative = torch::matmul(pose.rotation, R.transpose(1, 2));
  const auto cos = ((relative.diagonal(0, 1, 2).sum(-1) - 1) / 2).clamp(-1, 1);
  const double angle_deg = torch::acos(cos).max().item<double>() * 180.0 / M_PI;
  const double t_diff = testing::MaxAbsDiff(pose.translation, t);
  std::printf("bf16 vs released fp32: rotation %.4f deg, translation %.5f\n", angle_deg, t_diff);
  EXPECT_LT(angle_deg, 0.5);
  EXPECT_LT(t_diff, 1e-3);
}

}  // namespace
}  // namespace srpose
