// The training loop on keypoint-level synthetic pairs: it learns, it resumes exactly, it
// stops cleanly, and it refuses to continue on a NaN loss.
#include "srpose/train/trainer.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <memory>

#include "model/model_testing.h"
#include "srpose/core/config.h"
#include "srpose/core/file_io.h"
#include "srpose/core/precision.h"
#include "srpose/model/checkpoint.h"
#include "srpose/model/srpose_model.h"
#include "testing/testing.h"

namespace srpose {
namespace {

namespace fs = std::filesystem;

SyntheticKeypointOptions TinyData(int train_pairs) {
  SyntheticKeypointOptions d;
  d.num_keypoints = 48;
  d.descriptor_dim = 16;
  d.num_points = 80;
  d.train_pairs = train_pairs;
  d.val_pairs = 4;
  return d;
}

TrainSetup TinySetup(const FeatureSource* train, const FeatureSource* val, const std::string& dir) {
  TrainSetup s;
  s.model.n_layers = 1;
  s.model.num_heads = 2;
  s.model.d_model = 32;
  s.trainer.batch_size = 4;
  s.trainer.lr = 3e-3;
  s.trainer.epochs = 20;
  s.trainer.log_every = 5;
  s.trainer.workers = 1;
  s.trainer.seed = 3;
  s.train = train;
  s.val = val;
  s.out_dir = dir;
  s.config_yaml = "trainer:\n  epochs: 20\n";
  s.progress = false;
  return s;
}

std::vector<double> Column(const std::string& csv_path, const std::string& phase, int column) {
  std::ifstream in(csv_path);
  std::string line;
  std::vector<double> out;
  std::getline(in, line);
  while (std::getline(in, line)) {
    if (line.rfind(phase + ",", 0) != 0) continue;
    std::stringstream ss(line);
    std::string cell;
    for (int c = 0; c <= column; ++c) std::getline(ss, cell, ',');
    out.push_back(std::stod(cell));
  }
  return out;
}

void ExpectSameWeights(const std::string& a, const std::string& b) {
  const Checkpoint ca = LoadCheckpoint(a + "/last.ckpt"), cb = LoadCheckpoint(b + "/last.ckpt");
  ASSERT_EQ(ca.model_state.size(), cb.model_state.size());
  for (const auto& [key, tensor] : ca.model_state) {
    EXPECT_TRUE(torch::equal(tensor, cb.model_state.at(key))) << key;
  }
  for (const auto& [key, tensor] : ca.train_tensors) {
    EXPECT_TRUE(torch::equal(tensor, cb.train_tensors.at(key))) << key;
  }
}

TEST(Trainer, OverfitsAHandfulOfPairs) {
  const std::string dir = testing::TempDir();
  SyntheticKeypointSource train(TinyData(4), "train");
  TrainSetup s = TinySetup(&train, nullptr, dir);
  s.trainer.epochs = 300;  // one step per epoch: 4 pairs, batch 4
  s.trainer.log_every = 10;
  const TrainResult r = Train(s);
  EXPECT_EQ(r.steps, 300);
  const auto loss = Column(dir + "/metrics.csv", "train", 4);
  ASSERT_GE(loss.size(), 10u);
  EXPECT_LT(loss.back(), loss.front() / 10) << "first " << loss.front() << " last " << loss.back();
  EXPECT_TRUE(fs::exists(dir + "/last.ckpt"));
  EXPECT_TRUE(fs::exists(dir + "/curves.png"));
  EXPECT_TRUE(fs::exists(dir + "/config.yaml"));
}

TEST(Trainer, ResumeIsBitIdentical) {
  SyntheticKeypointSource train(TinyData(16), "train");
  SyntheticKeypointSource val(TinyData(16), "val");
  const std::string a = testing::TempDir() + "/a", b = testing::TempDir() + "/b";
  TrainSetup full = TinySetup(&train, &val, a);
  full.trainer.epochs = 3;  // 4 steps per epoch
  Train(full);
  TrainSetup first = TinySetup(&train, &val, b);
  first.trainer.epochs = 3;
  first.trainer.max_steps = 6;  // stops mid-epoch 1
  const TrainResult part = Train(first);
  EXPECT_TRUE(part.interrupted);
  EXPECT_EQ(part.steps, 6);
  TrainSetup rest = TinySetup(&train, &val, b);
  rest.trainer.epochs = 3;
  rest.resume = b + "/last.ckpt";
  const TrainResult done = Train(rest);
  EXPECT_EQ(done.steps, 12);
  ExpectSameWeights(a, b);
  // The resumed run's metrics continue the interrupted one's.
  EXPECT_EQ(Column(a + "/metrics.csv", "val", 15), Column(b + "/metrics.csv", "val", 15));
}

// The job reads the resumed checkpoint once and hands it over: the trainer does not read the
// file again (here it is overwritten with garbage first) and the run is the same.
// A source that records, at each batch the trainer fetches, whether `watched` was released.
class WatchingSource : public FeatureSource {
 public:
  WatchingSource(const FeatureSource& inner, std::weak_ptr<const Checkpoint>* watched)
      : inner_(inner), watched_(watched) {}
  size_t Size() const override { return inner_.Size(); }
  PairFeatures Get(size_t index) const override {
    held_while_training_ = held_while_training_ || !watched_->expired();
    return inner_.Get(index);
  }
  int descriptor_dim() const override { return inner_.descriptor_dim(); }
  bool held_while_training() const { return held_while_training_; }

 private:
  const FeatureSource& inner_;
  const std::weak_ptr<const Checkpoint>* watched_;
  mutable std::atomic<bool> held_while_training_{false};
};

TEST(Trainer, ResumeFromTheCheckpointTheJobReadIsBitIdentical) {
  SyntheticKeypointSource pairs(TinyData(16), "train");
  std::weak_ptr<const Checkpoint> watched;
  const WatchingSource train(pairs, &watched);
  const std::string a = testing::TempDir() + "/a", b = testing::TempDir() + "/b";
  TrainSetup full = TinySetup(&train, nullptr, a);
  full.trainer.epochs = 2;
  Train(full);
  TrainSetup first = TinySetup(&train, nullptr, b);
  first.trainer.epochs = 2;
  first.trainer.max_steps = 3;
  Train(first);
  TrainSetup rest = TinySetup(&train, nullptr, b);
  rest.trainer.epochs = 2;
  rest.resume = b + "/last.ckpt";
  rest.resumed = std::make_shared<const Checkpoint>(LoadCheckpoint(rest.resume));
  watched = rest.resumed;
  WriteFileAtomic(rest.resume, "not a checkpoint");
  EXPECT_FALSE(train.held_while_training());  // the first runs had nothing to watch
  EXPECT_EQ(Train(std::move(rest)).steps, 8);
  EXPECT_FALSE(train.held_while_training());  // released before the first resumed batch
  ExpectSameWeights(a, b);
}

// trainer.recompute_layers changes what backward keeps, not what it computes: the same
// parameters to float rounding, and the same function. One direction has no gradient in
// exact arithmetic: the self blocks' key bias (rows 3i + 1 of the interleaved Wqkv bias:
// softmax ignores a shift common to every key), whose rounding-level gradients Adam turns
// into steps of about the learning rate, different in each run; the outputs show that the
// difference changes nothing.
TEST(Trainer, RecomputeLayersTrainsTheSameParameters) {
  SyntheticKeypointSource train(TinyData(8), "train");
  const std::string a = testing::TempDir() + "/plain", b = testing::TempDir() + "/recompute";
  TrainSetup plain = TinySetup(&train, nullptr, a);
  plain.model.n_layers = 2;
  plain.trainer.epochs = 3;  // 2 steps per epoch
  TrainSetup recompute = plain;
  recompute.out_dir = b;
  recompute.trainer.recompute_layers = true;
  Train(plain);
  Train(recompute);
  const Checkpoint ca = LoadCheckpoint(a + "/last.ckpt"), cb = LoadCheckpoint(b + "/last.ckpt");
  ASSERT_EQ(ca.model_state.size(), cb.model_state.size());
  double moved = 0;
  for (const auto& [key, tensor] : ca.model_state) {
    const bool key_bias = key.find("self_attn.Wqkv.bias") != std::string::npos;
    const auto part = [&](const torch::Tensor& t) {
      // The query and value rows of the interleaved bias: every third row is a key's.
      return key_bias ? t.view({-1, 3}).index_select(1, torch::tensor({0, 2})) : t;
    };
    EXPECT_LT(testing::MaxAbsDiff(part(tensor), part(cb.model_state.at(key))), 1e-5) << key;
  }
  SRPose ma = BuildModel(ca, "plain"), mb = BuildModel(cb, "recompute");
  ma->eval();
  mb->eval();
  torch::NoGradGuard no_grad;
  const PoseInput in = testing::RandomInput(2, 40, 40, train.descriptor_dim());
  const PoseOutput oa = ma->forward(in), ob = mb->forward(in);
  EXPECT_LT(testing::MaxAbsDiff(oa.rotation, ob.rotation), 1e-5);
  EXPECT_LT(testing::MaxAbsDiff(oa.translation, ob.translation), 1e-5);
  // The runs did train: the initial weights (Setup seeds, then builds the model) moved.
  torch::manual_seed(static_cast<uint64_t>(plain.trainer.seed));
  SRPose fresh(plain.model, train.descriptor_dim());
  for (const auto& p : fresh->named_parameters()) {
    moved = std::max(moved, testing::MaxAbsDiff(p.value(), ca.model_state.at(p.key())));
  }
  EXPECT_GT(moved, 1e-3);
}

TEST(Trainer, StopFlagSavesALoadableCheckpoint) {
  SyntheticKeypointSource train(TinyData(16), "train");
  const std::string dir = testing::TempDir();
  std::atomic<bool> stop{true};
  TrainSetup s = TinySetup(&train, nullptr, dir);
  s.stop = &stop;
  const TrainResult r = Train(s);
  EXPECT_TRUE(r.interrupted);
  EXPECT_EQ(r.steps, 1);
  const Checkpoint ck = LoadCheckpoint(dir + "/last.ckpt");
  EXPECT_EQ(ck.train_values.at("step"), 1);
  BuildModel(ck, dir + "/last.ckpt");
}

// trainer.prefetch prepares batch k + 1 on another thread during step k: the batches, so
// every weight, loss and validation row, are those of loading in line, bit for bit.
TEST(Trainer, PrefetchingTrainsBitIdenticallyToLoadingInLine) {
  SyntheticKeypointSource train(TinyData(16), "train");
  SyntheticKeypointSource val(TinyData(16), "val");
  const std::string a = testing::TempDir() + "/prefetch", b = testing::TempDir() + "/inline";
  TrainSetup on = TinySetup(&train, &val, a);
  on.trainer.epochs = 2;  // 4 steps per epoch
  on.trainer.workers = 2;
  TrainSetup off = on;
  off.out_dir = b;
  off.trainer.prefetch = false;
  Train(on);
  Train(off);
  ExpectSameWeights(a, b);
  EXPECT_EQ(Column(a + "/metrics.csv", "train", 4), Column(b + "/metrics.csv", "train", 4));
  EXPECT_EQ(Column(a + "/metrics.csv", "val", 15), Column(b + "/metrics.csv", "val", 15));
}

// trainer.precision bf16 on the CPU (autocast): it learns as fp32 does, the weights and
// AdamW moments stay float32, and its first losses follow fp32's closely.
TEST(Trainer, Bf16LearnsWithFloat32MasterWeights) {
  SyntheticKeypointSource train(TinyData(4), "train");
  const std::string a = testing::TempDir() + "/fp32", b = testing::TempDir() + "/bf16";
  TrainSetup fp32 = TinySetup(&train, nullptr, a);
  fp32.trainer.epochs = 300;  // one step per epoch
  fp32.trainer.log_every = 10;
  TrainSetup bf16 = fp32;
  bf16.out_dir = b;
  bf16.trainer.precision = "bf16";
  SRPOSE_BF16_OR_SKIP(Train(bf16));
  Train(fp32);
  Train(bf16);
  const auto loss32 = Column(a + "/metrics.csv", "train", 4);
  const auto loss16 = Column(b + "/metrics.csv", "train", 4);
  ASSERT_EQ(loss16.size(), loss32.size());
  EXPECT_LT(loss16.back(), loss16.front() / 10) << loss16.front() << " -> " << loss16.back();
  EXPECT_NEAR(loss16.front(), loss32.front(), 0.05 * loss32.front());
  EXPECT_NE(loss16, loss32) << "autocast did not apply";
  const Checkpoint ck = LoadCheckpoint(b + "/last.ckpt");
  for (const auto& [key, tensor] : ck.model_state)
    EXPECT_EQ(tensor.scalar_type(), torch::kFloat32) << key;
  for (const auto& [key, tensor] : ck.train_tensors)
    EXPECT_EQ(tensor.scalar_type(), torch::kFloat32) << key;
}

// A source whose pair 0 has a NaN ground-truth translation.
class PoisonedSource : public FeatureSource {
 public:
  explicit PoisonedSource(const FeatureSource& inner) : inner_(inner) {}
  size_t Size() const override { return inner_.Size(); }
  int descriptor_dim() const override { return inner_.descriptor_dim(); }
  PairFeatures Get(size_t i) const override {
    PairFeatures p = inner_.Get(i);
    if (i == 0) p.T_0to1.t.x() = std::numeric_limits<double>::quiet_NaN();
    return p;
  }

 private:
  const FeatureSource& inner_;
};

TEST(Trainer, NanLossStopsWithAMessageAndKeepsTheLastCheckpoint) {
  SyntheticKeypointSource clean(TinyData(8), "train");
  const std::string dir = testing::TempDir();
  TrainSetup s = TinySetup(&clean, nullptr, dir);
  s.trainer.epochs = 2;
  Train(s);
  const Checkpoint before = LoadCheckpoint(dir + "/last.ckpt");
  PoisonedSource poisoned(clean);
  TrainSetup bad = TinySetup(&poisoned, nullptr, dir);
  bad.trainer.epochs = 4;
  bad.resume = dir + "/last.ckpt";
  try {
    Train(bad);
    FAIL() << "NaN loss not detected";
  } catch (const DivergedError& e) {
    EXPECT_NE(std::string(e.what()).find("diverged"), std::string::npos);
  }
  const Checkpoint after = LoadCheckpoint(dir + "/last.ckpt");
  EXPECT_GE(after.train_values.at("step"), before.train_values.at("step"));
  for (const auto& [key, tensor] : after.model_state) {
    EXPECT_TRUE(torch::isfinite(tensor).all().item<bool>()) << key;
  }
}

}  // namespace
}  // namespace srpose
