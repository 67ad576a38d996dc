// Parity with the released implementation: tests/data/parity_small.ckpt converted by our
// script and run in C++ reproduces tests/data/parity_small_io.npz.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "srpose/core/npz.h"
#include "srpose/model/checkpoint.h"
#include "testing/testing.h"

namespace srpose {
namespace {

torch::Tensor Load(const NpzArrays& z, const std::string& key) {
  return ToTensor(Member(z, key, "parity_small_io.npz"), key);
}

TEST(Parity, ConvertedReleasedCheckpointReproducesReleasedOutputs) {
  const std::string dir = testing::TempDir();
  const std::string converted = dir + "/parity.ckpt";
  std::string out;
  ASSERT_EQ(testing::ConvertParityCheckpoint(converted, &out), 0) << out;
  const Checkpoint ck = LoadCheckpoint(converted);
  EXPECT_EQ(ck.model.n_layers, 2);
  EXPECT_EQ(ck.model.num_heads, 4);
  EXPECT_EQ(ck.model.descriptor_dim, 256);
  EXPECT_EQ(ck.features, "superpoint");
  EXPECT_EQ(ck.extractor_state.size(), 24u);
  SRPose model = BuildModel(ck, converted);
  model->eval();
  const NpzArrays z = ReadNpz(testing::DataPath("parity_small_io.npz"));
  PoseInput in;
  in.keypoints0 = Load(z, "keypoints0");
  in.keypoints1 = Load(z, "keypoints1");
  in.descriptors0 = Load(z, "descriptors0");
  in.descriptors1 = Load(z, "descriptors1");
  in.intrinsics0 = Load(z, "intrinsics0");
  in.intrinsics1 = Load(z, "intrinsics1");
  torch::NoGradGuard no_grad;
  const PoseOutput pose = model->forward(in);
  EXPECT_LT(testing::MaxAbsDiff(pose.rotation, Load(z, "rotation")), 1e-4);
  EXPECT_LT(testing::MaxAbsDiff(pose.translation, Load(z, "translation")), 1e-4);
}

}  // namespace
}  // namespace srpose
