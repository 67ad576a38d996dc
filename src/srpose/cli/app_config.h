// The whole resolved config of a run: one section per component. Key names are shared by
// every subcommand (`--set model.n_layers=2` works everywhere).
#pragma once

#include <string>
#include <vector>

#include "datasets/options.h"
#include "eval/options.h"
#include "srpose/core/config.h"
#include "srpose/core/precision.h"
#include "srpose/features/options.h"
#include "srpose/model/loss.h"
#include "srpose/model/options.h"
#include "train/options.h"

namespace srpose::cli {

struct AppConfig {
  ModelOptions model;
  DetectorOptions detector;
  DataOptions data;
  TrainerOptions trainer;
  LossOptions loss;
  EvalOptions eval;
  // Checkpoint a training run starts from (fine-tuning); `--init` overrides it.
  std::string init;
  // Folder of the on-disk feature cache shared by training and evaluation.
  std::string cache_dir = "cache/features";

  template <class V>
  void Visit(V& v) {
    v.Section("model", model, "the SRPose regressor");
    v.Section("detector", detector, "the sparse detector (frozen unless detector.trainable)");
    v.Section("data", data, "the pair dataset");
    v.Section("trainer", trainer, "the training loop");
    v.Section("loss", loss, "loss weights");
    v.Section("eval", eval, "the evaluator and its baselines");
    v.Field("init", init, "checkpoint to start training from");
    v.Field("cache_dir", cache_dir, "on-disk feature cache folder");
  }
  void Check() const {
    CheckKey(detector.trainable == "none" || data.HasImages(), "detector.trainable",
             detector.trainable, "needs images to detect on; data.name " + data.name + " has none");
  }
};

// Loads --config (optional) and --set overrides, validates, and logs the resolved YAML.
AppConfig ResolveConfig(const std::string& config_path, const std::vector<std::string>& overrides,
                        std::string* resolved_yaml);
// The same from a config saved as text (e.g. in a checkpoint), named `name` in messages.
AppConfig ResolveConfigText(const std::string& text, const std::string& name,
                            const std::vector<std::string>& overrides, std::string* resolved_yaml);

class Args;

// --config, --set, --threads and --device: the flags every job-running subcommand shares.
void DeclareCommonFlags(Args* args);

struct CommonFlags {
  AppConfig config;           // resolved: defaults, then the config files, then --set
  std::string resolved_yaml;  // `config` as YAML
  ConfigSource user;          // what the user set (files and --set), without defaults
  int threads = 0;            // --threads; 0 = all cores
  std::string device;         // --device; empty when not given
};

// Reads the shared flags, resolves and validates the config and sets the thread count.
CommonFlags ReadCommonFlags(const Args& args);

// --precision of infer and eval: fp32, tf32 or bf16.
void DeclarePrecisionFlag(Args* args);
// The regressor's precision: --precision, else model.precision. --precision also sets the
// detector's where it has one (superpoint, disk: fp32 or bf16; tf32 there is fp32).
Precision ApplyPrecisionFlag(const Args& args, const ModelOptions& model,
                             DetectorOptions* detector);

}  // namespace srpose::cli
