#include "srpose/train/trainer.h"

#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "srpose/core/file_io.h"
#include "srpose/core/precision.h"
#include "srpose/core/progress.h"
#include "srpose/core/runtime.h"
#include "srpose/core/torch_compat.h"
#include "srpose/datasets/sampler.h"
#include "srpose/model/checkpoint.h"
#include "srpose/model/srpose_model.h"
#include "srpose/train/batch_pipeline.h"
#include "srpose/train/grad_clip.h"
#include "srpose/train/metrics_log.h"
#include "srpose/train/one_cycle.h"
#include "srpose/train/run_checkpoint.h"
#include "srpose/train/step_log.h"
#include "srpose/train/validator.h"
#include "srpose/viz/plot.h"

namespace srpose {
namespace {

std::string Fmt(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

class Run {
 public:
  explicit Run(TrainSetup setup)
      : s_(std::move(setup)),
        device_(s_.trainer.device),
        precision_(ParsePrecision(s_.trainer.precision, "trainer.precision")),
        model_(nullptr),
        sampler_(s_.train->Subsets(),
                 s_.trainer.samples_per_subset ? s_.trainer.samples_per_subset
                                               : s_.train->SamplesPerSubset(),
                 static_cast<uint64_t>(s_.trainer.seed), s_.trainer.shuffle),
        loader_(LoaderThreads(s_.trainer.workers)),
        checks_(BatchChecks::For(s_.model, s_.train->descriptor_dim())),
        batches_(*s_.train, &loader_, device_, checks_, s_.trainer.batch_size, s_.trainer.shuffle,
                 s_.trainer.prefetch) {
    CheckPrecision(precision_, device_, "trainer.precision");
    prefetch_ = s_.trainer.prefetch;
    world_ = s_.distributed ? s_.distributed->world_size() : 1;
    rank_ = s_.distributed ? s_.distributed->rank() : 0;
    const int64_t global_batch = int64_t{s_.trainer.batch_size} * world_;
    const auto pairs = static_cast<int64_t>(sampler_.EpochLength());
    // Shuffled epochs drop the remainder (batches wrap round the shard); in-order epochs
    // keep a short last batch, as the released DataLoader (drop_last false) does.
    steps_per_epoch_ = s_.trainer.shuffle ? std::max<int64_t>(1, pairs / global_batch)
                                          : (pairs + global_batch - 1) / global_batch;
    SRPOSE_CHECK(
        s_.trainer.shuffle || pairs / world_ > (steps_per_epoch_ - 1) * s_.trainer.batch_size,
        "trainer.shuffle false: ", pairs, " pairs in batches of ", s_.trainer.batch_size, " x ",
        world_, " processes leave a process no pair in the last batch");
    total_steps_ = steps_per_epoch_ * s_.trainer.epochs;
  }

  TrainResult Go() {
    const ScopedMatmulPrecision matmul_precision(precision_, device_);
    Setup();
    TrainResult result;
    ProgressBar bar("train", total_steps_, "steps", s_.progress && IsMain());
    bar.Update(step_);
    StepLog log;
    while (step_ < total_steps_) {
      const int64_t epoch = step_ / steps_per_epoch_;
      s_.train->StartEpoch(static_cast<uint64_t>(s_.trainer.seed), epoch);
      const auto shard =
          std::make_shared<const std::vector<size_t>>(sampler_.Shard(epoch, rank_, world_));
      for (int64_t in_epoch = step_ % steps_per_epoch_; in_epoch < steps_per_epoch_; ++in_epoch) {
        TrainStep(shard, in_epoch, &log);
        // The loss shown is the last row's: reading this step's would wait for the device.
        bar.Update(1, "epoch " + std::to_string(epoch) + " loss " + Fmt(last_loss_) + " | " +
                          Fmt(log.PairsPerSecond()) + " pairs/s");
        if (step_ % s_.trainer.log_every == 0 || step_ == total_steps_) LogTrain(epoch, &log);
        if (StopRequested(in_epoch)) {
          LogTrain(epoch, &log);
          SaveLast();
          result.interrupted = true;
          return Finish(result);
        }
      }
      log.CheckFinite(s_.out_dir);  // before the epoch's save
      EndEpoch(epoch);
    }
    return Finish(result);
  }

 private:
  bool IsMain() const { return rank_ == 0; }
  // A signal reaches one rank (or some) first: the ranks agree at the steps they log and at
  // each epoch's last step, which they reach together, so they save and stop at the same
  // one (a collective every step would make every CUDA step wait for the host).
  bool StopRequested(int64_t in_epoch) {
    if (s_.trainer.max_steps > 0 && step_ >= s_.trainer.max_steps) return true;
    const bool local = s_.stop && s_.stop->load();
    if (!s_.distributed) return local;
    const bool agree = step_ % s_.trainer.log_every == 0 || in_epoch + 1 == steps_per_epoch_;
    return agree && s_.distributed->AnyRank(local);
  }

  void Setup() {
    torch::manual_seed(static_cast<uint64_t>(s_.trainer.seed));
    model_ = SRPose(s_.model, s_.train->descriptor_dim());
    model_->set_recompute_layers(s_.trainer.recompute_layers);
    model_->set_attention(ParseAttentionPath(s_.trainer.attention));
    if (!s_.init.empty() && s_.resume.empty()) {
      const Checkpoint init = LoadCheckpoint(s_.init);
      LoadStateDict(*model_, init.model_state, s_.init);
      spdlog::info("fine-tuning from {}", s_.init);
    }
    model_->to(device_);
    model_->train();
    MakeOptimizer();
    if (!s_.resume.empty()) Resume();
    if (s_.distributed) {
      torch::NoGradGuard no_grad;
      s_.distributed->Broadcast(Parameters());
    }
    if (IsMain()) {
      EnsureWritableDir(s_.out_dir);
      RemoveStaleTemporaries(s_.out_dir);
      WriteFileAtomic(s_.out_dir + "/config.yaml", s_.config_yaml);
      WriteCsv();
    }
    spdlog::info(
        "training: {} pairs per epoch, {} steps per epoch x {} epochs, batch {} x {} process(es), "
        "{} parameters, {} on {}, {} loading threads{}",
        sampler_.EpochLength(), steps_per_epoch_, s_.trainer.epochs, s_.trainer.batch_size, world_,
        NumParameters(), PrecisionName(precision_), device_.str(), loader_.size(),
        prefetch_ ? " (next batch prefetched)" : "");
    if (precision_ == Precision::kTf32 && device_.is_cpu())
      spdlog::info("trainer.precision tf32 is fp32 on the CPU (TF32 is a CUDA tensor-core format)");
  }

  int64_t NumParameters() {
    int64_t n = 0;
    for (const auto& p : Parameters()) n += p.numel();
    return n;
  }

  // The model's parameters, then the detector's trainable ones as "extractor.<name>".
  NamedParameters NamedTrainables() const {
    NamedParameters out;
    for (const auto& item : model_->named_parameters()) out.emplace_back(item.key(), item.value());
    if (s_.detector) {
      for (const auto& [name, p] : s_.detector->TrainableParameters()) {
        out.emplace_back("extractor." + name, p);
      }
    }
    return out;
  }

  std::vector<torch::Tensor> Parameters() const {
    std::vector<torch::Tensor> out;
    for (const auto& item : NamedTrainables()) out.push_back(item.second);
    return out;
  }

  // Group 0: the model; group 1 (when the detector trains): its weights at a scaled LR.
  void MakeOptimizer() {
    torch::optim::AdamWOptions options(s_.trainer.lr);
    options.betas({s_.trainer.max_momentum, s_.trainer.beta2})
        .eps(s_.trainer.eps)
        .weight_decay(s_.trainer.weight_decay);
    std::vector<torch::optim::OptimizerParamGroup> groups;
    groups.emplace_back(model_->parameters(),
                        std::make_unique<torch::optim::AdamWOptions>(options));
    std::vector<torch::Tensor> detector;
    if (s_.detector) {
      for (const auto& item : s_.detector->TrainableParameters()) detector.push_back(item.second);
    }
    if (!detector.empty()) {
      auto scaled = std::make_unique<torch::optim::AdamWOptions>(options);
      scaled->lr(s_.trainer.lr * s_.trainer.detector_lr_scale);
      groups.emplace_back(detector, std::move(scaled));
    }
    optimizer_ = std::make_unique<torch::optim::AdamW>(std::move(groups), options);
  }

  void SetSchedule(const OneCycleValues& schedule) {
    auto& groups = optimizer_->param_groups();
    for (size_t g = 0; g < groups.size(); ++g) {
      auto& options = static_cast<torch::optim::AdamWOptions&>(groups[g].options());
      options.lr(g == 0 ? schedule.lr : schedule.lr * s_.trainer.detector_lr_scale);
      options.betas({schedule.beta1, s_.trainer.beta2});
    }
  }

  void Resume() {
    const std::shared_ptr<const Checkpoint> read =
        s_.resumed ? std::move(s_.resumed)
                   : std::make_shared<const Checkpoint>(LoadCheckpoint(s_.resume));
    const Checkpoint& ck = *read;
    LoadStateDict(*model_, ck.model_state, s_.resume);
    if (s_.detector && !ck.extractor_state.empty()) s_.detector->LoadWeights(ck.extractor_state);
    LoadOptimizer(NamedTrainables(), *optimizer_, ck, s_.resume);
    auto step = ck.train_values.find("step");
    SRPOSE_CHECK(step != ck.train_values.end(), s_.resume, ": not a training checkpoint (no step)");
    step_ = step->second;
    auto best = ck.train_strings.find("best_val_auc20");
    if (best != ck.train_strings.end()) best_auc20_ = std::stod(best->second);
    auto rows = ck.train_strings.find("metrics_csv");
    if (rows != ck.train_strings.end()) metrics_ = MetricsLog::FromCsv(rows->second, s_.resume);
    spdlog::info("resumed {} at step {}", s_.resume, step_);
  }

  using Shard = BatchPipeline::Shard;

  PoseOutput Forward(const PoseInput& input) {
    const ScopedAutocast autocast(AutocastState::For(precision_, device_.type()));
    return model_->forward(input);
  }

  void TrainStep(const Shard& shard, int64_t in_epoch, StepLog* log) {
    const OneCycleValues schedule = ScheduledOneCycle(s_.trainer, step_, steps_per_epoch_);
    SetSchedule(schedule);
    optimizer_->zero_grad();
    // With a trainable detector this runs SuperPoint, so it comes after zero_grad.
    const PairBatch batch = batches_.Next(shard, in_epoch, steps_per_epoch_);
    const PoseOutput out = Forward(batch.input);
    const LossTerms terms =
        PoseLoss(out.rotation, out.translation, batch.rotation, batch.translation, s_.loss);
    terms.total.backward();
    if (s_.distributed) {
      std::vector<torch::Tensor> grads;
      for (const auto& p : Parameters()) {
        if (!p.grad().defined()) p.mutable_grad() = torch::zeros_like(p);
        grads.push_back(p.grad());
      }
      s_.distributed->AllReduceMean(grads);
    }
    if (s_.trainer.grad_clip > 0) ClipGradNorm(Parameters(), s_.trainer.grad_clip);
    optimizer_->step();
    ++step_;
    lr_ = schedule.lr;
    log->Add(terms, batch.rotation.size(0) * world_, step_ - 1);
  }

  void LogTrain(int64_t epoch, StepLog* log) {
    if (log->steps() == 0) return;
    const MetricsRow row = log->TakeRow(epoch, step_, lr_, s_.out_dir);
    last_loss_ = row.loss;
    metrics_.Add(row);
    if (IsMain()) WriteCsv();
  }

  ValidationResult Validate() {
    if (!s_.val) return {};
    ValidationSetup v;
    v.batch_size = s_.trainer.batch_size;
    v.max_pairs = s_.trainer.val_pairs > 0 ? static_cast<size_t>(s_.trainer.val_pairs) : 0;
    v.loss = s_.loss;
    v.precision = precision_;
    return srpose::Validate(model_, *s_.val, v, &loader_);
  }

  void EndEpoch(int64_t epoch) {
    if (IsMain() && s_.val) {
      const ValidationResult v = Validate();
      MetricsRow row;
      row.phase = "val", row.epoch = epoch, row.step = step_, row.lr = lr_, row.loss = v.loss;
      row.val_auc5 = 100 * v.auc5, row.val_auc10 = 100 * v.auc10, row.val_auc20 = 100 * v.auc20;
      row.val_median_rot_deg = v.median_rot_deg;
      row.val_median_t_deg = v.median_t_deg;
      row.val_median_t_m = v.median_t_m;
      metrics_.Add(row);
      spdlog::info(
          "epoch {} val: loss {:.4f}, AUC@5/10/20 {:.2f}/{:.2f}/{:.2f}, median rot {:.2f} deg, t "
          "{:.2f} deg, {:.3f} m",
          epoch, v.loss, 100 * v.auc5, 100 * v.auc10, 100 * v.auc20, v.median_rot_deg,
          v.median_t_deg, v.median_t_m);
      if (v.auc20 > best_auc20_) {
        best_auc20_ = v.auc20;
        SaveCheckpointTo(s_.out_dir + "/best.ckpt");
      }
    }
    if (IsMain()) {
      WriteCsv();
      SaveLast();
      if (s_.trainer.checkpoint_every > 0 && (epoch + 1) % s_.trainer.checkpoint_every == 0) {
        char name[64];
        std::snprintf(name, sizeof(name), "/epoch_%04lld.ckpt", static_cast<long long>(epoch + 1));
        SaveCheckpointTo(s_.out_dir + name);
      }
    }
    if (s_.distributed) s_.distributed->Barrier();
  }

  void SaveLast() {
    if (IsMain()) SaveCheckpointTo(s_.out_dir + "/last.ckpt");
  }

  void SaveCheckpointTo(const std::string& path) {
    Checkpoint ck;
    ck.model = model_->options();
    ck.features = s_.features;
    ck.num_keypoints = s_.num_keypoints;
    for (const auto& [k, v] : StateDict(*model_)) ck.model_state[k] = v.detach().to(torch::kCPU);
    ck.config = s_.config_yaml;
    ck.detector = s_.detector_yaml;
    ck.extractor_state = s_.detector ? s_.detector->Weights() : s_.extractor;
    if (s_.detector) ck.extractor_trainable = s_.detector->options().trainable;
    SaveOptimizer(NamedTrainables(), *optimizer_, &ck);
    ck.train_values["step"] = step_;
    ck.train_values["steps_per_epoch"] = steps_per_epoch_;
    ck.train_strings["best_val_auc20"] = Fmt(best_auc20_);
    ck.train_strings["metrics_csv"] = metrics_.Csv();
    SaveCheckpoint(ck, path);
    last_checkpoint_ = path;
  }

  void WriteCsv() { WriteFileAtomic(s_.out_dir + "/metrics.csv", metrics_.Csv()); }

  // Data parallelism must keep every rank's parameters equal; checked once at the end.
  void CheckRanksAgree() {
    if (!s_.distributed) return;
    torch::NoGradGuard no_grad;
    std::vector<torch::Tensor> flat;
    for (const auto& p : Parameters()) flat.push_back(p.detach().reshape(-1));
    const auto mine = torch::cat(flat);
    auto reference = mine.clone();
    s_.distributed->Broadcast({reference});
    const double diff = (mine - reference).abs().max().item<double>();
    spdlog::info("rank {}: max parameter difference to rank 0: {:.3g}", rank_, diff);
    SRPOSE_CHECK(diff <= 1e-5, "rank ", rank_, " diverged from rank 0 (max difference ", diff, ")");
  }

  TrainResult Finish(TrainResult result) {
    CheckRanksAgree();
    result.steps = step_;
    result.best_val_auc20 = best_auc20_;
    result.last_checkpoint = s_.out_dir + "/last.ckpt";
    if (IsMain()) result.curves_png = WriteCurves();
    return result;
  }

  std::string WriteCurves();

  TrainSetup s_;
  torch::Device device_;
  Precision precision_;
  bool prefetch_ = false;
  SRPose model_;
  std::unique_ptr<torch::optim::AdamW> optimizer_;
  EpochSampler sampler_;
  int world_ = 1, rank_ = 0;
  int64_t steps_per_epoch_ = 1, total_steps_ = 1, step_ = 0;
  double lr_ = 0, last_loss_ = 0, best_auc20_ = -1;
  MetricsLog metrics_;
  WorkerPool loader_;  // fetches the pairs of a batch (trainer.workers)
  BatchChecks checks_;
  BatchPipeline batches_;
  std::string last_checkpoint_;
};

std::string Run::WriteCurves() {
  viz::Series loss{"train loss", {}, {}}, val_loss{"val loss", {}, {}},
      auc{"val AUC@20 (%)", {}, {}}, lr{"learning rate", {}, {}},
      rot{"train rot err (deg)", {}, {}}, vrot{"val median rot err (deg)", {}, {}};
  const auto add = [](viz::Series* series, double x, double y) {
    series->xs.push_back(x), series->ys.push_back(y);
  };
  for (const MetricsRow& r : metrics_.rows()) {
    const double step = static_cast<double>(r.step);
    if (r.phase == "train") {
      add(&loss, step, r.loss), add(&lr, step, r.lr), add(&rot, step, r.err_rot_deg);
    } else {
      add(&val_loss, step, r.loss), add(&auc, step, r.val_auc20);
      add(&vrot, step, r.val_median_rot_deg);
    }
  }
  viz::LinePlot p1{"loss", "step", "loss", {loss, val_loss}};
  viz::LinePlot p2{"rotation error", "step", "degrees", {rot, vrot}};
  viz::LinePlot p3{"validation AUC@20", "step", "percent", {auc}};
  viz::LinePlot p4{"1cycle learning rate", "step", "lr", {lr}};
  p3.markers = true;
  cv::Mat top, bottom, all;
  cv::hconcat(viz::RenderLinePlot(p1), viz::RenderLinePlot(p2), top);
  cv::hconcat(viz::RenderLinePlot(p3), viz::RenderLinePlot(p4), bottom);
  cv::vconcat(top, bottom, all);
  std::vector<uchar> png;
  cv::imencode(".png", all, png);
  const std::string path = s_.out_dir + "/curves.png";
  WriteFileAtomic(path, std::string(png.begin(), png.end()));
  return path;
}

}  // namespace

int LoaderThreads(int workers) {
  if (workers > 0) return workers;
  const char* local = std::getenv("LOCAL_WORLD_SIZE");
  const int processes = local ? std::max(1, std::atoi(local)) : 1;
  return DefaultThreads(processes);
}

TrainResult Train(TrainSetup setup) {
  SRPOSE_CHECK(setup.train && setup.train->Size() > 0, "training: the train split is empty");
  SRPOSE_CHECK(!setup.out_dir.empty(), "training: no output folder (--out)");
  setup.trainer.Check();
  Run run(std::move(setup));
  return run.Go();
}

}  // namespace srpose
