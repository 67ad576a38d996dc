// The training loop: AdamW + 1cycle over per-scene epochs of cached features (or of images
// through a trainable SuperPoint, TrainSetup::detector), validation
// each epoch, atomic checkpoints (last, best by val AUC@20, every K epochs), metrics.csv,
// exact resume, data-parallel gradients, and a PNG of the curves at the end.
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

// Thrown when the loss becomes NaN or infinite; the last good checkpoint is kept.
class DivergedError : public Error {
 public:
  using Error::Error;
};

TrainResult Train(TrainSetup setup);

// The trainer's loading threads for trainer.workers: `workers`, or for 0 the cores shared
// by the processes on this machine (torchrun's LOCAL_WORLD_SIZE).
int LoaderThreads(int workers);

// Validation numbers of a model on a feature source (error path (a) of docs/DATA.md 9.1).
struct ValidationResult {
  double loss = 0, auc5 = 0, auc10 = 0, auc20 = 0;
  double median_rot_deg = 0, median_t_deg = 0, median_t_m = 0;
  size_t pairs = 0;
};

}  // namespace srpose
