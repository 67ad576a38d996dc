// The library jobs as the `srpose` subcommands and the Python module run them: what a
// config and a few call-level choices (files, device, precision) make of each job, decided
// here once so that both front ends run the same thing.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "srpose/core/config.h"
#include "srpose/core/precision.h"
#include "srpose/eval/pipeline.h"
#include "srpose/features/detector.h"
#include "srpose/jobs/app_config.h"
#include "srpose/model/checkpoint.h"
#include "srpose/srpose.h"
#include "srpose/train/distributed.h"
#include "srpose/train/export_features.h"
#include "srpose/train/job.h"

namespace srpose {

// The regressor's precision: `value` (none: model.precision); a given value also sets the
// detector's where it has one (superpoint, disk: fp32 or bf16; tf32 there is fp32).
// `what` names the value in messages (e.g. "--precision").
Precision ResolvePrecision(const std::optional<std::string>& value, const std::string& what,
                           const ModelOptions& model, DetectorOptions* detector);

// How `srpose infer` and the Python module's PoseEstimator serve a checkpoint: the detector
// it records (api/serving.h) under `user`'s detector.* keys, on `device` when given, then
// `adjust` (the CLI's detector flags), with the regressor at `precision` (none: `model`'s).
struct ServingRequest {
  ConfigSource user;
  std::string device;                    // "" = the detector's (or the CPU)
  std::optional<std::string> precision;  // fp32, tf32, bf16
  std::string precision_what = "precision";
  ModelOptions model;  // the config's model section (its precision)
  std::function<DetectorOptions(DetectorOptions)> adjust;
};
PoseEstimator ServeCheckpoint(const Checkpoint& checkpoint, const std::string& path,
                              const ServingRequest& request);

struct TrainRequest {
  std::string config;                  // YAML file; "" = the resumed run's, else defaults
  std::vector<std::string> overrides;  // "key=value", after the config
  std::string init;                    // checkpoint to fine-tune from ("" = the config's init)
  std::string resume;                  // run folder (its last.ckpt) or checkpoint ("" = none)
  std::string out_dir;                 // "" = the resumed run's folder, else runs/<config stem>
  DistributedOptions distributed;
  bool progress = true;
  const std::atomic<bool>* stop = nullptr;
};

// The training job of a request: its config resolved (a resumed run without a config file
// takes the one saved in its checkpoint), every option in place.
TrainJob PrepareTrainJob(const TrainRequest& request);

// The evaluation job of a config: SRPose from `checkpoint` ("" for baselines only) served
// with the detector it records under the `detector` keys the user set (`user`), on
// `device`, at `precision` (none: model.precision; see ResolvePrecision).
eval::EvalJob PrepareEvalJob(const AppConfig& config, const ConfigSource& user,
                             const std::string& checkpoint, const std::string& device,
                             const std::optional<std::string>& precision);

// A detector on its own (`srpose detect`, srpose.detect): its weights from
// detector.weights, else from `checkpoint` (an srpose checkpoint or extractor file).
std::unique_ptr<Detector> MakeStandaloneDetector(const DetectorOptions& options,
                                                 const std::string& checkpoint);

}  // namespace srpose
