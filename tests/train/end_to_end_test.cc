// Training through the detector (detector.trainable): with nothing trainable it equals the
// frozen path bit for bit (by construction: the same weight layout, hence the same
// convolution kernels on any CPU class), the detector's weights step at the scaled learning rate,
// and resume restores them and their optimizer state exactly.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "srpose/datasets/options.h"
#include "srpose/features/superpoint.h"
#include "srpose/model/checkpoint.h"
#include "srpose/model/srpose_model.h"
#include "srpose/train/one_cycle.h"
#include "srpose/train/trainer.h"
#include "testing/testing.h"

namespace srpose {
namespace {

// Rendered pairs of small images (96 to 128 pixels wide) detected at 96 x 72.
DataOptions TinyImages(int train_pairs) {
  DataOptions d;
  d.name = "synthetic";
  d.synthetic.train_pairs = train_pairs;
  d.synthetic.val_pairs = 2;
  d.synthetic.pairs_per_scene = 4;
  d.synthetic.width_range = {96, 128};
  d.synthetic.texture_bank = 4;
  d.synthetic.texture_size = 64;
  return d;
}

DetectorOptions TinyDetector(const std::string& trainable) {
  DetectorOptions o;
  o.resize = "96x72";
  o.max_keypoints = 32;
  o.trainable = trainable;
  return o;
}

TensorMap RandomSuperPointWeights() {
  torch::manual_seed(7);
  SuperPointNet net;
  return StateDict(*net);
}

TrainSetup TinySetup(const FeatureSource* train, const std::string& dir) {
  TrainSetup s;
  s.model.n_layers = 1;
  s.model.num_heads = 2;
  s.model.d_model = 32;
  s.trainer.batch_size = 4;
  s.trainer.lr = 3e-3;
  s.trainer.epochs = 2;
  s.trainer.log_every = 1;
  s.trainer.workers = 1;
  s.trainer.seed = 5;
  s.train = train;
  s.out_dir = dir;
  s.features = "superpoint";
  s.progress = false;
  return s;
}

// The end-to-end source and its detector, kept together.
struct EndToEnd {
  EndToEnd(const std::string& trainable, int pairs)
      : detector(TinyDetector(trainable), RandomSuperPointWeights()),
        source(MakeEndToEndSource(TinyImages(pairs), "train", detector)) {}
  TrainableSuperPoint detector;
  std::unique_ptr<FeatureSource> source;
};

void ExpectEqualTensors(const TensorMap& a, const TensorMap& b) {
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [key, tensor] : a) {
    ASSERT_TRUE(b.count(key)) << key;
    EXPECT_TRUE(torch::equal(tensor, b.at(key))) << key;
  }
}

TEST(EndToEnd, NoneDetectsAndTrainsExactlyLikeTheFrozenPath) {
  const std::string dir = testing::TempDir();
  const auto frozen_detector = MakeDetector(TinyDetector("none"), RandomSuperPointWeights());
  const auto frozen =
      MakeFeatureSource(TinyImages(8), "train", frozen_detector.get(), dir + "/cache");
  EndToEnd none("none", 8);
  WorkerPool workers(2);
  const auto batch = none.source->GetBatch({0, 1, 2, 3}, &workers);
  for (size_t i = 0; i < batch.size(); ++i) {
    const PairFeatures want = frozen->Get(i);
    EXPECT_TRUE(torch::equal(batch[i].keypoints0, want.keypoints0)) << i;
    EXPECT_TRUE(torch::equal(batch[i].descriptors1, want.descriptors1)) << i;
    EXPECT_FALSE(batch[i].descriptors0.requires_grad());
  }
  // The attention kernel in both: in the frozen run the prefetching loader detects the next
  // batch while the step's kernel runs, and must find its products as the none run does.
  TrainSetup f = TinySetup(frozen.get(), dir + "/frozen");
  f.trainer.attention = "fused";
  Train(f);
  TrainSetup s = TinySetup(none.source.get(), dir + "/none");
  s.trainer.attention = "fused";
  s.detector = &none.detector;
  Train(s);
  const Checkpoint a = LoadCheckpoint(dir + "/frozen/last.ckpt");
  const Checkpoint b = LoadCheckpoint(dir + "/none/last.ckpt");
  EXPECT_EQ(b.train_values.at("step"), 4);
  ExpectEqualTensors(a.model_state, b.model_state);
  ExpectEqualTensors(a.train_tensors, b.train_tensors);  // no detector state either
  ExpectEqualTensors(RandomSuperPointWeights(), b.extractor_state);
  EXPECT_EQ(b.extractor_trainable, "none");
}

double MaxChange(const TensorMap& before, const TensorMap& after, const std::string& prefix) {
  double change = 0;
  for (const auto& [key, tensor] : after) {
    if (key.rfind(prefix, 0) == 0) {
      change = std::max(change, testing::MaxAbsDiff(tensor, before.at(key)));
    }
  }
  return change;
}

// trainer.prefetch reads, decodes and stacks batch k + 1's images during step k (they do
// not depend on the weights); SuperPoint still runs in the step. Training equals loading in
// line bit for bit, the trained detector included.
TEST(EndToEnd, PrefetchedImagesTrainBitIdenticallyToLoadingInLine) {
  const std::string dir = testing::TempDir();
  Checkpoint runs[2];
  for (int prefetch = 0; prefetch < 2; ++prefetch) {
    EndToEnd all("all", 8);
    TrainSetup s = TinySetup(all.source.get(), dir + "/" + std::to_string(prefetch));
    s.detector = &all.detector;
    s.trainer.prefetch = prefetch == 1;
    s.trainer.workers = 2;
    Train(s);
    runs[prefetch] = LoadCheckpoint(s.out_dir + "/last.ckpt");
  }
  EXPECT_EQ(runs[1].train_values.at("step"), 4);
  ExpectEqualTensors(runs[0].model_state, runs[1].model_state);
  ExpectEqualTensors(runs[0].extractor_state, runs[1].extractor_state);
  ExpectEqualTensors(runs[0].train_tensors, runs[1].train_tensors);
  EXPECT_GT(MaxChange(RandomSuperPointWeights(), runs[1].extractor_state, "conv1a"), 0);
}

TEST(EndToEnd, DetectorWeightsStepAtTheScaledLearningRate) {
  const std::string dir = testing::TempDir();
  EndToEnd head("descriptor_head", 4);
  TrainSetup s = TinySetup(head.source.get(), dir);
  s.trainer.max_steps = 1;
  s.trainer.weight_decay = 0;  // Adam's first step then moves each weight by exactly +-LR
  s.trainer.detector_lr_scale = 0.25;
  s.detector = &head.detector;
  Train(s);
  const Checkpoint ck = LoadCheckpoint(dir + "/last.ckpt");
  EXPECT_EQ(ck.extractor_trainable, "descriptor_head");
  const TensorMap start = RandomSuperPointWeights();
  torch::manual_seed(static_cast<uint64_t>(s.trainer.seed));  // the trainer's model init
  const TensorMap model_start = StateDict(*SRPose(s.model, superpoint::kDescriptorDim));
  const double lr = OneCycle(s.trainer, 0, 2).lr;  // step 0 of 2 (2 epochs of one step)
  EXPECT_NEAR(MaxChange(model_start, ck.model_state, ""), lr, 1e-3 * lr);
  EXPECT_NEAR(MaxChange(start, ck.extractor_state, "convDb"), 0.25 * lr, 1e-3 * lr);
  EXPECT_NEAR(MaxChange(start, ck.extractor_state, "convDa"), 0.25 * lr, 1e-3 * lr);
  EXPECT_EQ(MaxChange(start, ck.extractor_state, "conv1"), 0);
  EXPECT_EQ(MaxChange(start, ck.extractor_state, "convP"), 0);
  EXPECT_TRUE(ck.train_tensors.count("adamw.extractor.convDb.weight.exp_avg"));
  EXPECT_FALSE(ck.train_tensors.count("adamw.extractor.conv1a.weight.exp_avg"));
}

TEST(EndToEnd, ResumeRestoresTheDetectorAndItsOptimizerState) {
  const std::string dir = testing::TempDir();
  {
    EndToEnd all("all", 8);
    TrainSetup full = TinySetup(all.source.get(), dir + "/full");
    full.detector = &all.detector;
    Train(full);
  }
  {
    EndToEnd all("all", 8);
    TrainSetup first = TinySetup(all.source.get(), dir + "/parts");
    first.detector = &all.detector;
    first.trainer.max_steps = 3;
    EXPECT_TRUE(Train(first).interrupted);
  }
  EndToEnd all("all", 8);  // fresh detector weights: resume must bring the trained ones back
  TrainSetup rest = TinySetup(all.source.get(), dir + "/parts");
  rest.detector = &all.detector;
  rest.resume = dir + "/parts/last.ckpt";
  EXPECT_EQ(Train(rest).steps, 4);
  const Checkpoint a = LoadCheckpoint(dir + "/full/last.ckpt");
  const Checkpoint b = LoadCheckpoint(dir + "/parts/last.ckpt");
  ExpectEqualTensors(a.model_state, b.model_state);
  ExpectEqualTensors(a.extractor_state, b.extractor_state);
  ExpectEqualTensors(a.train_tensors, b.train_tensors);
  EXPECT_GT(MaxChange(RandomSuperPointWeights(), b.extractor_state, "conv1a"), 0);
  EXPECT_TRUE(b.train_tensors.count("adamw.extractor.conv1a.weight.exp_avg_sq"));
}

}  // namespace
}  // namespace srpose
