// What serves a model checkpoint at inference, decided in one place for the C++ API,
// `srpose infer` and `srpose eval`: the detector the checkpoint records (unless the caller
// says otherwise) and the frozen model.
#pragma once

#include <torch/types.h>

#include <memory>
#include <string>

#include "srpose/core/config.h"
#include "srpose/features/detector.h"
#include "srpose/model/checkpoint.h"

namespace srpose {

// The detector a checkpoint records: Checkpoint::detector, else the `detector` section of
// its saved config, else (converted released checkpoints) the defaults with the name of
// Checkpoint::features. A keypoint-level model (features synthetic_keypoints) recording
// nothing gets the default detector of its descriptor width (128: SIFT, else SuperPoint).
DetectorOptions RecordedDetector(const Checkpoint& checkpoint, const std::string& path);

// RecordedDetector with every `detector.*` key that `user` sets (a config file and --set
// overrides) laid over it, read and checked as a config section.
DetectorOptions ServingDetector(const Checkpoint& checkpoint, const std::string& path,
                                const ConfigSource& user);

// The detector for `options` serving the checkpoint `path`: checked against it
// (CheckDetectorServesCheckpoint), with the SuperPoint weights ChooseSuperPointWeights
// picks. Throws naming the checkpoint when SuperPoint has no weights.
std::unique_ptr<Detector> MakeServingDetector(const DetectorOptions& options,
                                              const Checkpoint& checkpoint,
                                              const std::string& path);

// The checkpoint's model in eval mode with frozen parameters, on `device`.
SRPose LoadFrozenModel(const Checkpoint& checkpoint, const std::string& path, torch::Device device);

}  // namespace srpose
