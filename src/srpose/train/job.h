// `srpose train` as a library call, beside eval's RunEvalJob: builds the detector (or the
// trainable SuperPoint), the train / val feature sources and the process group from the
// options, fills the training setup and runs the loop (train/trainer.h).
#pragma once

#include <atomic>
#include <memory>
#include <string>

#include "srpose/datasets/options.h"
#include "srpose/features/options.h"
#include "srpose/model/loss.h"
#include "srpose/model/options.h"
#include "srpose/train/distributed.h"
#include "srpose/train/options.h"
#include "srpose/train/trainer.h"

namespace srpose {

struct TrainJob {
  ModelOptions model;
  DetectorOptions detector;
  DataOptions data;
  TrainerOptions trainer;
  LossOptions loss;
  std::string init;  // checkpoint to fine-tune from, or empty
  std::string cache_dir = "cache/features";
  std::string config_yaml;  // the resolved config: saved in the run folder and checkpoints
  std::string out_dir;      // the run folder
  std::string resume;       // checkpoint to continue, or empty
  std::shared_ptr<const Checkpoint> resumed;  // `resume` as read once (PrepareTrainJob), or null
  // Which rank this process is; the job takes its timeout from trainer.dist_timeout_s.
  DistributedOptions distributed;
  const std::atomic<bool>* stop = nullptr;  // set (e.g. by SIGINT) to save and return
  bool progress = true;
};

// The detector of a run whose trainer is on `rank_device` (RankDevice): detector.device
// unset follows it, "cuda" is the rank's GPU as for the trainer; a trainable detector on
// another device is refused (its gradients join the model's optimizer and all-reduce), a
// frozen one may run elsewhere (its features move to the trainer).
DetectorOptions RunDetectorOptions(const DetectorOptions& detector, const std::string& rank_device,
                                   const DistributedOptions& ranks);

// The job is consumed: its resumed checkpoint is released once the trainer has restored it.
// Throws srpose::Error on a bad setup (a folder that already holds a run without resume,
// SuperPoint without weights, a descriptor width the model does not take).
TrainResult RunTrainJob(TrainJob job);

}  // namespace srpose
