// The training loop: AdamW + 1cycle over per-scene epochs of cached features (or of images
// through a trainable SuperPoint, TrainSetup::detector), validation
// each epoch, atomic checkpoints (last, best by val AUC@20, every K epochs), metrics.csv,
// exact resume, data-parallel gradients, and a PNG of the curves at the end.
//
// Its parts: batch_pipeline.h (the steps' batches, checked once and copied to the device,
// prefetched), step_log.h (the logged sums, read once per row; divergence), validator.h
// (the validation pass) and run_checkpoint.h (the optimizer state in checkpoints).
//
// Run directory (only rank 0 writes): config.yaml, metrics.csv, last.ckpt, best.ckpt,
// epoch_XXXX.ckpt, curves.png.
#pragma once

#include <atomic>
#include <memory>
#include <string>

#include "srpose/features/trainable_superpoint.h"
#include "srpose/model/checkpoint.h"
#include "srpose/model/loss.h"
#include "srpose/model/options.h"
#include "srpose/train/distributed.h"
#include "srpose/train/feature_source.h"
#include "srpose/train/options.h"
#include "srpose/train/step_log.h"
#include "srpose/train/validator.h"

namespace srpose {

struct TrainSetup {
  TrainerOptions trainer;
  ModelOptions model;
  LossOptions loss;
  const FeatureSource* train = nullptr;
  const FeatureSource* val = nullptr;  // may be null: no validation
  std::string out_dir;
  std::string config_yaml;             // saved in the run folder and every checkpoint
  std::string detector_yaml;           // the detector options recorded in checkpoints
  std::string features = "synthetic";  // detector name recorded in checkpoints
  int64_t num_keypoints = 0;
  TensorMap extractor;  // detector weights stored in every checkpoint (SuperPoint), may be empty
  // End to end (detector.trainable): the SuperPoint that `train` / `val` detect with. Its
  // trainable weights get their own AdamW group (lr x trainer.detector_lr_scale) and are
  // saved, fine-tuned, as the checkpoints' extractor (restored by resume).
  TrainableSuperPoint* detector = nullptr;
  std::string init;    // checkpoint to start from (fine-tuning), or empty
  std::string resume;  // checkpoint to continue, or empty
  // `resume` as already read (by the job); null: the trainer reads it. Released once its
  // weights, optimizer state and log are restored: the run does not hold a second model.
  std::shared_ptr<const Checkpoint> resumed;
  Distributed* distributed = nullptr;       // null: one process
  const std::atomic<bool>* stop = nullptr;  // set (e.g. by SIGINT) to save and return
  bool progress = true;
};

struct TrainResult {
  int64_t steps = 0;         // total steps done (including resumed ones)
  bool interrupted = false;  // stopped by `stop` or max_steps before the end
  double best_val_auc20 = -1;
  std::string last_checkpoint;
  std::string curves_png;
};

TrainResult Train(TrainSetup setup);

// The trainer's loading threads for trainer.workers: `workers`, or for 0 the cores shared
// by the processes on this machine (torchrun's LOCAL_WORLD_SIZE).
int LoaderThreads(int workers);

}  // namespace srpose
