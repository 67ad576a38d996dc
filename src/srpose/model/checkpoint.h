// Checkpoints: one file holding the model's hyper-parameters and weights, the detector's
// weights (SuperPoint `extractor.` tensors, when present), the resolved config and, for
// training runs, the optimizer / scheduler / RNG state.
//
// Format: a torch.save-compatible zip of a dict (torch::pickle_save), so Python reads it
// with torch.load and `scripts/convert_official_checkpoint.py` writes it:
//   {"format": "srpose", "version": 1, "hyper_parameters": {...}, "model": {name: tensor},
//    "extractor": {name: tensor}, "extractor_trainable": str, "detector": str, "config": str,
//    "train": {"tensors": {...}, "values": {...}, "strings": {...}}}
// The file is read by core/checkpoint_file.h (one reader, one set of errors).
// Writes are atomic (temporary file, then rename).
#pragma once

#include <torch/nn/module.h>

#include <map>
#include <string>

#include "srpose/core/checkpoint_file.h"
#include "srpose/model/options.h"

namespace srpose {

struct Checkpoint {
  ModelOptions model;  // hyper-parameters (descriptor_dim set)
  std::string features = "superpoint";
  int64_t num_keypoints = 1024;
  TensorMap model_state;      // SRPose parameters, released names without `module.`
  TensorMap extractor_state;  // SuperPoint weights without `extractor.`, may be empty
  // detector.trainable of the run that wrote it: anything but none means extractor_state
  // was fine-tuned with the pose loss (and then wins over detector.weights at inference).
  std::string extractor_trainable = "none";
  // What serves it: the YAML of the detector options of the run that wrote it (the
  // `detector` config section), "" when unrecorded (converted released checkpoints:
  // `features` names the detector). api/serving.h reads it.
  std::string detector;
  std::string config;  // resolved YAML of the run that wrote it
  // Training state, empty for converted checkpoints.
  TensorMap train_tensors;
  std::map<std::string, int64_t> train_values;
  std::map<std::string, std::string> train_strings;
};

Checkpoint LoadCheckpoint(const std::string& path);
void SaveCheckpoint(const Checkpoint& checkpoint, const std::string& path);

// Copies `state` into module's parameters and buffers; refuses missing, unexpected or
// mis-shaped tensors, naming them (`what` is e.g. the checkpoint path).
void LoadStateDict(torch::nn::Module& module, const TensorMap& state, const std::string& what);
TensorMap StateDict(const torch::nn::Module& module);

}  // namespace srpose

#include "srpose/model/srpose_model.h"

namespace srpose {
// Builds the model a checkpoint describes and loads its weights (strictly).
SRPose BuildModel(const Checkpoint& checkpoint, const std::string& what);
}  // namespace srpose
