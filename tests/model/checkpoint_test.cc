#include "srpose/model/checkpoint.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <fstream>

#include "model/model_testing.h"
#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "testing/testing.h"

namespace srpose {
namespace {

void ExpectLoadError(const std::function<void()>& f, const std::string& fragment) {
  try {
    f();
    FAIL() << "accepted; expected an error containing '" << fragment << "'";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

Checkpoint MakeCheckpoint(SRPose& model) {
  Checkpoint ck;
  ck.model = model->options();
  ck.features = "sift";
  ck.model_state = StateDict(*model);
  ck.config = "model:\n  n_layers: 2\n";
  ck.train_tensors["adam.exp_avg.0"] = torch::randn({3});
  ck.train_values["step"] = 42;
  ck.train_strings["rng"] = "state text";
  return ck;
}

TEST(Checkpoint, RoundTripGivesTheSameModelAndState) {
  SRPose model(testing::SmallOptions(), 16);
  const auto dir = testing::TempDir();
  const Checkpoint ck = MakeCheckpoint(model);
  SaveCheckpoint(ck, dir + "/a.ckpt");
  const Checkpoint back = LoadCheckpoint(dir + "/a.ckpt");
  EXPECT_EQ(back.model.n_layers, 2);
  EXPECT_EQ(back.model.d_model, 32);
  EXPECT_EQ(back.model.descriptor_dim, 16);
  EXPECT_EQ(back.features, "sift");
  EXPECT_EQ(back.config, ck.config);
  EXPECT_EQ(back.train_values.at("step"), 42);
  EXPECT_EQ(back.train_strings.at("rng"), "state text");
  EXPECT_TRUE(torch::equal(back.train_tensors.at("adam.exp_avg.0"), ck.train_tensors.at("adam.exp_avg.0")));
  SRPose loaded = BuildModel(back, "a.ckpt");
  const PoseInput in = testing::RandomInput(1, 12, 14, 16);
  torch::NoGradGuard no_grad;
  EXPECT_TRUE(torch::equal(loaded->forward(in).rotation, model->forward(in).rotation));
}

TEST(Checkpoint, PythonReadsIt) {
  SRPose model(testing::SmallOptions(), 16);
  const auto dir = testing::TempDir();
  SaveCheckpoint(MakeCheckpoint(model), dir + "/a.ckpt");
  std::string out;
  ASSERT_EQ(testing::RunCommand("/usr/bin/python3 -c \"import torch; c = torch.load('" + dir +
                                    "/a.ckpt'); print(c['format'], c['hyper_parameters']['n_layers'], "
                                    "tuple(c['model']['posenc.weight'].shape))\"",
                                &out),
            0)
      << out;
  EXPECT_NE(out.find("srpose 2 (8, 2)"), std::string::npos) << out;
}

TEST(Checkpoint, RefusesMissingUnexpectedAndMisShapedTensors) {
  SRPose model(testing::SmallOptions(), 16);
  Checkpoint ck = MakeCheckpoint(model);
  Checkpoint missing = ck;
  missing.model_state.erase("transformers.1.cross_attn.to_v.bias");
  ExpectLoadError([&] { BuildModel(missing, "m.ckpt"); },
                  "m.ckpt: missing tensors: transformers.1.cross_attn.to_v.bias");
  Checkpoint shaped = ck;
  shaped.model_state["posenc.weight"] = torch::zeros({8, 3});
  ExpectLoadError([&] { BuildModel(shaped, "s.ckpt"); }, "mis-shaped tensors: posenc.weight");
  Checkpoint extra = ck;
  extra.model_state["bogus.weight"] = torch::zeros({1});
  ExpectLoadError([&] { BuildModel(extra, "e.ckpt"); }, "unexpected tensors: bogus.weight");
  Checkpoint other_arch = ck;
  other_arch.model.n_layers = 3;
  ExpectLoadError([&] { BuildModel(other_arch, "o.ckpt"); }, "missing tensors: transformers.2");
}

TEST(Checkpoint, RefusesFilesThatAreNotCheckpoints) {
  SRPose model(testing::SmallOptions(), 16);
  const auto dir = testing::TempDir();
  SaveCheckpoint(MakeCheckpoint(model), dir + "/a.ckpt");
  const std::string bytes = ReadFile(dir + "/a.ckpt");
  WriteFileAtomic(dir + "/truncated.ckpt", bytes.substr(0, bytes.size() / 2));
  ExpectLoadError([&] { LoadCheckpoint(dir + "/truncated.ckpt"); }, "truncated.ckpt: not a readable");
  WriteFileAtomic(dir + "/text.ckpt", "hello, I am not a checkpoint");
  ExpectLoadError([&] { LoadCheckpoint(dir + "/text.ckpt"); }, "text.ckpt");
  WriteFileAtomic(dir + "/empty.ckpt", "");
  ExpectLoadError([&] { LoadCheckpoint(dir + "/empty.ckpt"); }, "empty file");
  ExpectLoadError([&] { LoadCheckpoint(dir + "/none.ckpt"); }, "no such file");
  // A tensor saved by Python is a valid zip but not a checkpoint dict.
  std::string out;
  ASSERT_EQ(testing::RunCommand("/usr/bin/python3 -c \"import torch; torch.save(torch.zeros(3), '" +
                                    dir + "/tensor.pt')\"",
                                &out),
            0);
  ExpectLoadError([&] { LoadCheckpoint(dir + "/tensor.pt"); }, "not an srpose checkpoint");
}

TEST(Checkpoint, RefusesAPickleThatWouldRunCodeNamingTheGlobal) {
  // torch.save of a checkpoint whose model dict holds os.system("touch MARKER").
  const auto dir = testing::TempDir();
  std::string out;
  const std::string python =
      "import os, torch\n"
      "class Evil:\n"
      "  def __reduce__(self): return (os.system, ('touch " +
      dir +
      "/MARKER',))\n"
      "torch.save({'format': 'srpose', 'version': 1, 'model': {'w': "
      "torch.zeros(2), 'e': [Evil()]}}, '" +
      dir + "/evil.ckpt')";
  ASSERT_EQ(testing::RunCommand("/usr/bin/python3 -c \"" + python + "\"", &out), 0) << out;
  ExpectLoadError([&] { LoadCheckpoint(dir + "/evil.ckpt"); },
                  dir + "/evil.ckpt: refused pickle global posix.system");
  EXPECT_FALSE(std::filesystem::exists(dir + "/MARKER"));
}

TEST(Checkpoint, ReleasedLightningFileAsksForTheConverter) {
  ExpectLoadError([&] { LoadCheckpoint(testing::DataPath("parity_small.ckpt")); },
                  "convert_official_checkpoint.py");
}

}  // namespace
}  // namespace srpose
